"""Colours and sizes shared by every view (one place to restyle the pictures)."""

from __future__ import annotations

BACKGROUND = "#f6f5f0"  # map paper
FIGURE = "#ffffff"
GRID = "#dedbd2"

OBSTACLE_FACE = "#525c69"  # obstacle at the vehicle's altitude (or any 2D obstacle)
OBSTACLE_EDGE = "#2f3640"
OBSTACLE_FACE_OFF = "#b7bcc4"  # 3D obstacle entirely above or below the vehicle
WIRE = "#2f3640"  # centre line of thin walls and wires
WIRE_OFF = "#8d949e"  # ... of a 3D wire entirely above or below the vehicle

GROUND_FACE = "#d9c7a7"
GROUND_EDGE = "#8a6d3b"

TRAIL = "#1f6fb4"
VEHICLE = "#0b3d91"
VEHICLE_EDGE = "#ffffff"
VELOCITY = "#111111"

START = "#333333"
GOAL = "#2a9d3f"

RADAR_CLEAR = "#3aa6b9"  # a bin that sees nothing
RADAR_HIT = "#e4572e"  # a bin that sees an obstacle
RADAR_OUTLINE = "#6b7b8c"

TEXT = "#222222"
MUTED_TEXT = "#555555"

#: Seconds of flight the velocity arrow stands for (arrow length = |v| * this, m).
VELOCITY_ARROW_S = 2.0
#: Reference image size (pixels) at which font and marker sizes are 1x.
REFERENCE_PX = 640.0

#: One colour per policy across every panel and figure (``radar-avoid figures`` and the demo).
POLICY_COLORS = {
    "nominal": "#7f7f7f",
    "basic": "#000000",
    "random": "#1f77b4",
    "random_cycle": "#17becf",
    "turn": "#d62728",
    "turn_follow": "#ff7f0e",
    "safe": "#2ca02c",
    "perpendicular": "#9467bd",
    "climb": "#8c564b",
    "combined": "#bcbd22",
}
#: Line style of the project's non-paper variants (the paper's laws are solid).
VARIANT_LINESTYLE = "--"


def policy_color(name: str) -> str:
    """The colour of policy ``name`` (a law name; other names get a neutral dark grey)."""
    return POLICY_COLORS.get(name, "#444444")
