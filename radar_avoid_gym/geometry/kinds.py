"""The obstacle kind codes: column 0 of a packed obstacle row (:mod:`.packed`), one definition.

Plain module-level ``int`` constants (not an :class:`enum.IntEnum`): numba reads a global
``int`` as a compile-time constant inside ``@njit`` code (a comparison ``kind == SPHERE``
compiles to a literal compare), and the packed rows store the code as a float64 that numpy
compares with the same constant. The 3D codes are those of the exact cone module
(:mod:`.cone3d`), the 2D ones start at 10 so a row's kind also tells its dimension.

Note: numba's on-disk cache is keyed on the source file of each compiled function, not on
the globals it imports, so changing a code here needs a cleared ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

__all__ = ["SPHERE", "CAPSULE", "CYLINDER", "BOX", "CIRCLE", "SEGMENT", "POLYGON", "KINDS_2D", "KINDS_3D", "KINDS"]

# 3D kinds
SPHERE: int = 0
CAPSULE: int = 1
CYLINDER: int = 2
BOX: int = 3
# 2D kinds
CIRCLE: int = 10
SEGMENT: int = 11
POLYGON: int = 12

#: The kinds of a 2D world and of a 3D world.
KINDS_2D: tuple[int, ...] = (CIRCLE, SEGMENT, POLYGON)
KINDS_3D: tuple[int, ...] = (SPHERE, CAPSULE, CYLINDER, BOX)
#: Every kind, 3D first (the order of :data:`radar_avoid_gym.geometry.packed.KINDS`).
KINDS: tuple[int, ...] = KINDS_3D + KINDS_2D
