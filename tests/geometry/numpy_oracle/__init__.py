"""The former numpy implementation of the geometry, kept as the reference oracle of the kernels.

``OracleWorld`` answers ``clearance``, ``swept_collision`` and ``radar_scan`` as the package did
before the compiled core (its 3D scan is the ray-traced approximation). Nothing in the package
imports it.
"""

from .world import OracleWorld

__all__ = ["OracleWorld"]
