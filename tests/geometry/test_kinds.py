"""The obstacle kind codes have one definition (geometry/kinds.py) that every user reads."""

from __future__ import annotations

import pathlib
import re

from radar_avoid_gym.geometry import compiled, cone3d, kinds, packed
from radar_avoid_gym.geometry.world import World
from radar_avoid_gym.geometry.primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere

NAMES = ("SPHERE", "CAPSULE", "CYLINDER", "BOX", "CIRCLE", "SEGMENT", "POLYGON")
ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_codes_are_distinct_ints_and_the_modules_share_them():
    codes = [getattr(kinds, n) for n in NAMES]
    assert all(type(c) is int for c in codes) and len(set(codes)) == len(codes)
    assert set(kinds.KINDS) == set(codes) and packed.KINDS == kinds.KINDS
    assert set(kinds.KINDS_2D) | set(kinds.KINDS_3D) == set(codes) and not set(kinds.KINDS_2D) & set(kinds.KINDS_3D)
    for n in NAMES:
        assert getattr(compiled, n) == getattr(kinds, n)
    for n in ("SPHERE", "CAPSULE", "CYLINDER", "BOX"):
        assert getattr(cone3d, n) == getattr(kinds, n)


def test_no_other_source_assigns_a_kind_code():
    pattern = re.compile(r"^\s*(" + "|".join(NAMES) + r")\s*(:\s*int\s*)?=", re.M)
    hits = []
    for top in ("radar_avoid_gym", "baselines", "training"):
        for path in (ROOT / top).rglob("*.py"):
            if path.name != "kinds.py" and pattern.search(path.read_text()):
                hits.append(str(path.relative_to(ROOT)))
    assert hits == []


def test_packed_rows_carry_the_codes():
    w2 = World(
        2,
        [Circle((0.0, 0.0), 1.0), Segment((0.0, 0.0), (1.0, 1.0), 0.1), Polygon(((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)))],
    )
    w3 = World(
        3,
        [
            Sphere((0.0, 0.0, 1.0), 1.0),
            Capsule((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), 0.1),
            Cylinder((0.0, 0.0), 1.0, 0.0, 2.0),
            Box((0.0, 0.0, 1.0), (1.0, 1.0, 1.0)),
        ],
    )
    assert w2.packed.obs[:, 0].tolist() == [kinds.CIRCLE, kinds.SEGMENT, kinds.POLYGON]
    assert w3.packed.obs[:, 0].tolist() == [kinds.SPHERE, kinds.CAPSULE, kinds.CYLINDER, kinds.BOX]
