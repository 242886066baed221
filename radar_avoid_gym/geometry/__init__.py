"""Obstacle geometry: primitives, the batched World, and the radar scan."""

from .primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from . import scan3d as scan3d
from .world import World

__all__ = ["World", "Circle", "Segment", "Polygon", "Sphere", "Capsule", "Cylinder", "Box"]
