"""Colours and sizes shared by every view (one place to restyle the pictures).

What the colours mean (the legend of every picture):

* dark grey: static obstacles (light grey in 3D: entirely above or below the vehicle; dots: point trees);
* amber: moving obstacles at the frame's time (light amber in 3D: above or below the vehicle),
  each with a brown arrow from its centre (segment/capsule: midpoint) to where it will be in
  :data:`MOVING_ARROW_S` s;
* dark blue disc, blue line and black arrow: the vehicle, its path and its velocity
  (:data:`VELOCITY_ARROW_S` s of flight);
* purple discs and lines: the other vehicles flying in the same field and their paths;
* hollow square: start; green star and disc: goal region;
* teal / red-orange sector or cone: the radar (clear bins / bins that see something).
"""

from __future__ import annotations

BACKGROUND = "#f6f5f0"  # map paper
FIGURE = "#ffffff"
GRID = "#dedbd2"

OBSTACLE_FACE = "#525c69"  # obstacle at the vehicle's altitude (or any 2D obstacle)
OBSTACLE_EDGE = "#2f3640"
OBSTACLE_FACE_OFF = "#b7bcc4"  # 3D obstacle entirely above or below the vehicle
WIRE = "#2f3640"  # centre line of thin walls and wires
WIRE_OFF = "#8d949e"  # ... of a 3D wire entirely above or below the vehicle

MOVING_FACE = "#e0a526"  # moving obstacle (any 2D one, or a 3D one at the vehicle's altitude)
MOVING_EDGE = "#7a5200"
MOVING_FACE_OFF = "#f1d596"  # 3D moving obstacle entirely above or below the vehicle
MOVING_WIRE = "#7a5200"  # centre line of moving segments and capsules
MOVING_WIRE_OFF = "#b8955a"
MOVING_VELOCITY = "#6b3d00"  # a moving obstacle's velocity arrow

OTHER_VEHICLE = "#8e44ad"  # the other vehicles of a shared field
OTHER_VEHICLE_EDGE = "#ffffff"
OTHER_TRAIL = "#b78fd0"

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
#: Seconds of motion a moving obstacle's arrow stands for (arrow length = |v| * this, m).
MOVING_ARROW_S = 1.0
#: Reference image size (pixels) at which font and marker sizes are 1x.
REFERENCE_PX = 640.0

#: One colour per reactive law across every panel and figure (``radar-avoid figures``, the bench plot).
POLICY_COLORS = {
    "nominal": "#7f7f7f",
    "basic": "#000000",
    "random": "#1f77b4",
    "random_cycle": "#17becf",
    "turn": "#d62728",
    "turn_follow": "#ff7f0e",
    "wall_follow": "#7b4f00",
    "safe": "#2ca02c",
    "perpendicular": "#9467bd",
    "climb": "#8c564b",
    "combined": "#bcbd22",
}
#: One marker per reactive law (matplotlib marker codes), so that curves drawn over each other stay apart.
POLICY_MARKERS = {
    "nominal": "X",
    "basic": "s",
    "random": "o",
    "random_cycle": "v",
    "turn": "^",
    "turn_follow": ">",
    "wall_follow": "<",
    "safe": "D",
    "perpendicular": "P",
    "climb": "*",
    "combined": "8",
}
#: Colours of the other policies (learned agents, training runs, unknown names): none is a law's colour.
OTHER_POLICY_COLORS = (
    "#e377c2",
    "#aa3377",
    "#006d5b",
    "#b8860b",
    "#4b3f9e",
    "#c0392b",
    "#0077bb",
    "#6b8e23",
    "#ee3377",
    "#5d4037",
    "#009988",
    "#a05195",
)
#: Every marker the policy styles use, in the order collisions are resolved in.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "8", "h", "p", "d", "H")
#: Line style of the project's non-paper variants (the paper's laws are solid).
VARIANT_LINESTYLE = "--"


def policy_color(name: str) -> str:
    """The colour of policy ``name`` (a law name; other names get a neutral dark grey)."""
    return POLICY_COLORS.get(name, "#444444")
