"""``wall_follow`` (2D): a wall-following reactive law with a short radar memory -- NOT one of the
paper's laws -- and the study that measures it (fig. 7, a seeded family of walls, the forest).

The paper's ``turn`` slides along a long wall ever slower (the creep: at fig. 7 it crawls at
about 0.11 m/s, 0.37 m from the wall, when the 100 s run out) because with one radar bin the
wall is reported along the velocity, so eq. 6 removes the very component of the command that
carries the vehicle along the wall. ``wall_follow`` does not apply eq. 6 once it follows a wall:
it steers the radar's range reading to the value a straight wall at the set clearance gives when
the vehicle flies parallel to it, and flies at a set speed.

Run the study (tables in ``out/wall_follow/wall_follow.md``, picture ``wall_follow_fig7.png``)::

    python -m radar_avoid_gym.baselines.wall_follow --out out/wall_follow

Frames and units: world frame (x east, y north), metres, seconds, m/s; angles in radians unless
a name ends in ``_deg``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from .avoidance import rotate_2d
from .policy import Perception, ReactivePolicy

__all__ = [
    "FAMILY_RANGES",
    "HELD_OUT_DRAW",
    "STUDY_LAWS",
    "TUNE_DRAW",
    "WallCase",
    "WallFollow2DLaw",
    "main",
    "run_study",
    "wall_family",
]

#: Modes of the law (column 0 of its state).
GOAL, FOLLOW = 0.0, 1.0
#: Columns of the state: mode, time in FOLLOW (s), remembered return (x, y) relative to the vehicle
#: (m), previous velocity (x, y) (m/s), memory valid (0/1), previous range (m), filtered range
#: rate (m/s), previous range was a detection (0/1).
STATE_COLUMNS = ("mode", "t_follow", "return_x", "return_y", "v_prev_x", "v_prev_y", "has_return",
                 "r_prev", "r_rate", "prev_seen")


def _real(name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False,
          unit: str = "") -> float:
    """``value`` as a float in the stated interval, else ``ValueError`` naming ``name`` and the interval."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    ok = isinstance(value, Real) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if ok and math.isfinite(v):
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    else:
        ok = False
    if not ok:
        raise ValueError(f"{name} must be a real number in {interval}{' ' + unit if unit else ''}, got {value!r:.80}")
    return v


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(n > 1e-12, n, 1.0)[:, None], n


class WallFollow2DLaw(ReactivePolicy):
    """``wall_follow`` (2D) -- NOT one of the paper's laws: follow a wall it has seen at a set
    clearance, and leave it when the goal is clear. It removes the creep of the paper's ``turn``.

    Two modes (kept per environment in the recurrent state, reset at ``episode_start``):

    * GOAL: eqs. 6-8 (``v_cmd = v_mod``, the basic modification of every law). When eq. 6 acts
      and the range is within ``r_f + r_cr`` (``r_cr`` of eq. 8) -> FOLLOW.
    * FOLLOW, the obstacle on the left for ``direction="right"`` (the paper's right turn), on the
      right for ``"left"``. ``r_f = clearance / sin(theta / 2)`` is the range the radar reports
      of a straight wall at ``clearance`` flown parallel to it (the wall meets the cone's edge;
      theta: the FOV). The command is ``v_follow`` along the radar axis turned by
      ``delta = clip(gain (r_p - r_f) / r_f, -90 deg, max_steer_deg)`` toward the wall side,
      where ``r_p = r + lookahead min(dr/dt, 0)`` is the range predicted from the range rate
      (an obstacle met head on turns the vehicle away before it is close); the speed falls
      linearly from ``v_follow`` at ``r_f`` to ``speed_floor v_follow`` at ``clearance / 2``.
      With nothing in sight the vehicle orbits the remembered return at ``clearance`` (tangent
      plus ``orbit_gain`` radial correction, at ``min(v_follow, 0.8 sqrt(a_max clearance))``),
      which rounds a wall's end; without a remembered return it turns toward the wall side.
      Leave -> GOAL after ``min_follow`` s in FOLLOW when the goal lies more than
      ``leave_margin_deg`` on the free side of the radar axis and nothing is in sight within
      ``r_f + r_cr + clearance``.

    What it remembers (its state, :data:`STATE_COLUMNS`), from past observations only:

    * the last return within ``2 r_f``, as a point: range ``r`` at the bearing of the cone's
      edge on the wall side (where a wall beside the vehicle meets the cone), kept relative to
      the vehicle by dead reckoning on the observed velocity, ``dx = (v_prev + v) dt / 2`` (the
      env's trapezoidal step); forgotten beyond ``2 r_f``;
    * the previous range and a low-passed range rate (time constant ``rate_tau``), reset when
      the range jumps (another obstacle, or none);
    * the previous velocity, the mode and the time spent in FOLLOW.

    It reads the radar as one cone: the smallest range over all bins and the radar axis (the
    bins' bearings are not used). Only the observation and the env's constants (``dt``,
    ``v_max``, ``a_max``, the FOV and range) are used. Deterministic (no draws).

    Errata followed: those of eqs. 6-8 in GOAL mode (eq. 6 with ``e0``; eq. 8 with ``v . e0``
    clipped at 0); FOLLOW uses none of the paper's equations.

    :param clearance: distance to keep from a followed wall (m), in (0, 0.9 range sin(theta / 2)).
    :param direction: ``"right"`` (default: turn right, the wall on the left) or ``"left"``.
    :param v_follow: following speed (m/s), in (0, v_max], default ``0.8 v_max``.
    :param gain: steering gain (rad per relative range error), in (0, 10], default 1.
    :param max_steer_deg: largest steering toward the wall side (deg), in (0, 90], default 60.
    :param leave_margin_deg: how far the goal must lie on the free side to leave (deg), in [0, 45), default 5.
    :param orbit_gain: radial gain of the orbit (rad per relative distance error), in (0, 10], default 1.
    :param lookahead: horizon of the range prediction (s), in [0, 10], default 1.
    :param rate_tau: time constant of the range-rate filter (s), in [dt, 10], default 0.1.
    :param min_follow: least time in FOLLOW before leaving (s), in [0, 100], default 1.
    :param speed_floor: least speed as a fraction of ``v_follow`` close to the wall, in (0, 1], default 0.2.
    """

    name = "wall_follow"
    dims = (2,)
    paper = False
    state_size = len(STATE_COLUMNS)

    def __init__(
        self,
        *args: Any,
        clearance: float = 1.0,
        direction: str = "right",
        v_follow: float | None = None,
        gain: float = 1.0,
        max_steer_deg: float = 60.0,
        leave_margin_deg: float = 5.0,
        orbit_gain: float = 1.0,
        lookahead: float = 1.0,
        rate_tau: float = 0.1,
        min_follow: float = 1.0,
        speed_floor: float = 0.2,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        veh, radar = self.config.vehicle, self.config.radar
        self.half_angle = float(radar.half_angle)
        c_hi = 0.9 * radar.range * math.sin(self.half_angle)
        self.clearance = _real("clearance", clearance, 0.0, c_hi, lo_open=True, hi_open=True, unit="m")
        if direction not in ("right", "left"):
            raise ValueError(f"direction must be one of ('right', 'left'), got {direction!r:.80}")
        self.turn_direction = direction
        self._sigma = 1.0 if direction == "right" else -1.0
        self.v_follow = _real("v_follow", 0.8 * veh.v_max if v_follow is None else v_follow, 0.0, veh.v_max,
                              lo_open=True, unit="m/s")
        self.gain = _real("gain", gain, 0.0, 10.0, lo_open=True)
        self.max_steer_deg = _real("max_steer_deg", max_steer_deg, 0.0, 90.0, lo_open=True, unit="deg")
        self.leave_margin_deg = _real("leave_margin_deg", leave_margin_deg, 0.0, 45.0, hi_open=True, unit="deg")
        self.orbit_gain = _real("orbit_gain", orbit_gain, 0.0, 10.0, lo_open=True)
        self.lookahead = _real("lookahead", lookahead, 0.0, 10.0, unit="s")
        self.rate_tau = _real("rate_tau", rate_tau, veh.dt, 10.0, unit="s")
        self.min_follow = _real("min_follow", min_follow, 0.0, 100.0, unit="s")
        self.speed_floor = _real("speed_floor", speed_floor, 0.0, 1.0, lo_open=True)
        #: range of a straight wall at ``clearance`` flown parallel to it (m)
        self.r_follow = self.clearance / math.sin(self.half_angle)
        #: speed of the orbit of a remembered return (m/s)
        self.v_orbit = min(self.v_follow, 0.8 * math.sqrt(veh.a_max * self.clearance))

    def _params(self) -> dict[str, Any]:
        return {
            "clearance": self.clearance, "direction": self.turn_direction, "v_follow": self.v_follow,
            "gain": self.gain, "max_steer_deg": self.max_steer_deg, "leave_margin_deg": self.leave_margin_deg,
            "orbit_gain": self.orbit_gain, "lookahead": self.lookahead, "rate_tau": self.rate_tau,
            "min_follow": self.min_follow, "speed_floor": self.speed_floor,
        }

    def _command(self, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        veh = self.config.vehicle
        sg = self._sigma
        st = state.copy()
        mode = st[:, 0]
        q = st[:, 2:4]
        has = st[:, 6] > 0.5
        # the remembered return, carried by dead reckoning (the env's trapezoidal step)
        q -= (st[:, 4:6] + p.velocity) * (veh.dt / 2.0)
        st[:, 4:6] = p.velocity
        h, _ = _unit(p.axis)
        r = p.r0
        seen = p.detected
        m_range = 2.0 * self.r_follow
        near = seen & (r <= m_range)
        edge = rotate_2d(h, -sg * self.half_angle)  # the cone's edge on the wall side
        q[near] = r[near, None] * edge[near]
        has = (has | near) & (np.einsum("ij,ij->i", q, q) <= m_range * m_range)
        # range rate, low-passed; a jump (another obstacle, or none) restarts it
        r_prev, rate, prev_seen = st[:, 7], st[:, 8], st[:, 9] > 0.5
        smooth = seen & prev_seen & (np.abs(r - r_prev) < 2.0 * veh.v_max * veh.dt + 0.02)
        a = min(1.0, veh.dt / self.rate_tau)
        rate = np.where(smooth, rate + a * ((r - r_prev) / veh.dt - rate), 0.0)
        st[:, 7], st[:, 8], st[:, 9] = r, rate, seen
        # mode switches
        g, _ = _unit(p.goal_vector)
        goal_left = h[:, 0] * g[:, 1] - h[:, 1] * g[:, 0]  # sin of the goal's angle ccw from the axis
        enter = (mode == GOAL) & p.active & (r <= self.r_follow + p.r_cr)
        st[enter, 1] = 0.0
        mode[enter] = FOLLOW
        st[mode == FOLLOW, 1] += veh.dt
        free = sg * goal_left < -math.sin(math.radians(self.leave_margin_deg))
        clear = ~seen | (r > self.r_follow + p.r_cr + self.clearance)
        leave = (mode == FOLLOW) & (st[:, 1] > self.min_follow) & free & clear
        mode[leave] = GOAL
        st[:, 0] = mode
        st[:, 2:4] = q
        st[:, 6] = has
        # FOLLOW: steer the predicted range to r_follow (delta > 0: toward the wall side)
        r_pred = r + self.lookahead * np.minimum(rate, 0.0)
        delta = np.clip(self.gain * (r_pred - self.r_follow) / self.r_follow, -math.pi / 2.0,
                        math.radians(self.max_steer_deg))
        c_lo = 0.5 * self.clearance
        speed = self.v_follow * np.clip((r - c_lo) / (self.r_follow - c_lo), self.speed_floor, 1.0)
        d = rotate_2d(h, -sg * delta)
        # nothing in sight: orbit the remembered return at the clearance
        qh, qn = _unit(q)
        tangent = rotate_2d(qh, sg * math.pi / 2.0)
        phi = np.clip(self.orbit_gain * (qn - self.clearance) / self.clearance, -math.radians(self.max_steer_deg),
                      math.radians(self.max_steer_deg))
        orbit = ~seen & has
        d[orbit] = rotate_2d(tangent, -sg * phi)[orbit]
        speed[orbit] = self.v_orbit
        v_cmd = p.v_mod.copy()
        f = mode == FOLLOW
        v_cmd[f] = speed[f, None] * d[f]
        return v_cmd, st


# ---------------------------------------------------------------------------- the wall family
#: The family's draws: the one the law's defaults were chosen on, and one never used for that.
TUNE_DRAW, HELD_OUT_DRAW = 0, 1
#: Ranges of the family (uniform draws): distance start -> wall along the path, wall -> goal (m);
#: wall angle off the path's normal (deg); wall length (m); share of the length on the turn
#: (right) side of the crossing; number of openings (integer, inclusive); opening width (m);
#: wall thickness (m); heading of the path (deg).
FAMILY_RANGES: Mapping[str, tuple[float, float]] = {
    "approach_m": (25.0, 50.0),
    "beyond_m": (15.0, 50.0),
    "angle_deg": (-45.0, 45.0),
    "length_m": (15.0, 60.0),
    "right_share": (0.15, 0.85),
    "openings": (0, 2),
    "opening_m": (1.0, 6.0),
    "thickness_m": (0.0, 0.5),
    "heading_deg": (0.0, 360.0),
}


@dataclass(frozen=True)
class WallCase:
    """One wall of the family: endpoints (m), the world, and the drawn parameters."""

    start: tuple[float, float]
    goal: tuple[float, float]
    world: Any
    params: Mapping[str, Any]


def _wall_case(rng: np.random.Generator) -> WallCase:
    from radar_avoid_gym.geometry.primitives import Segment
    from radar_avoid_gym.geometry.world import World

    R = FAMILY_RANGES
    heading = math.radians(rng.uniform(*R["heading_deg"]))
    a, b = rng.uniform(*R["approach_m"]), rng.uniform(*R["beyond_m"])
    alpha = math.radians(rng.uniform(*R["angle_deg"]))
    length, share = rng.uniform(*R["length_m"]), rng.uniform(*R["right_share"])
    n_open = int(rng.integers(R["openings"][0], R["openings"][1] + 1))
    thick = rng.uniform(*R["thickness_m"])
    u = np.array([math.cos(heading), math.sin(heading)])
    along = math.cos(alpha) * np.array([-u[1], u[0]]) + math.sin(alpha) * u  # along the wall, to the left
    cross = a * u
    goal = cross + b * u
    right_end = cross - share * length * along
    widths = rng.uniform(*R["opening_m"], n_open)
    centres = np.sort(rng.uniform(0.1 * length, 0.9 * length, n_open))
    solid, s0 = [], 0.0
    for c, w in zip(centres, widths):
        if c - w / 2.0 - s0 > 1.0:
            solid.append((s0, c - w / 2.0))
        s0 = max(s0, c + w / 2.0)
    solid.append((s0, length))
    r = thick / 2.0
    shapes = [Segment(tuple(right_end + along * (p + r)), tuple(right_end + along * (q - r)), r)
              for p, q in solid if q - p > 2.0 * r + 1e-6]
    params = {"approach_m": a, "beyond_m": b, "angle_deg": math.degrees(alpha), "length_m": length,
              "right_share": share, "openings_m": [float(w) for w in widths], "thickness_m": thick,
              "heading_deg": math.degrees(heading)}
    return WallCase((0.0, 0.0), (float(goal[0]), float(goal[1])), World(2, shapes), params)


def wall_family(draw: int, n: int = 20) -> list[WallCase]:
    """``n`` walls drawn from :data:`FAMILY_RANGES` by the generator seeded with ``[draw, 0xA11]``.

    Each wall crosses the straight start-goal path (start at the origin) at ``approach_m``; the
    goal lies ``beyond_m`` behind it. :data:`TUNE_DRAW` is the draw the law's defaults were
    chosen on, :data:`HELD_OUT_DRAW` one never used for that.
    """
    if isinstance(draw, bool) or not isinstance(draw, (int, np.integer)) or draw < 0:
        raise ValueError(f"draw must be an integer >= 0, got {draw!r:.80}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 10_000:
        raise ValueError(f"n must be an integer in [1, 10000], got {n!r:.80}")
    rng = np.random.default_rng([int(draw), 0xA11])
    return [_wall_case(rng) for _ in range(int(n))]


# ---------------------------------------------------------------------------- the study
#: The laws compared in the study.
STUDY_LAWS = ("wall_follow", "turn", "turn_follow")
ENV_2D = "RadarAvoid2D-v0"


def _fig7_runs(law: str, seeds: Sequence[int], record: bool = False) -> tuple[list, list]:
    """``law`` on fig. 7 as the claims measure it: the preset's wall shifted along x per seed."""
    from radar_avoid_gym.evaluation import evaluate
    from radar_avoid_gym.figures import _fig7_walls
    from radar_avoid_gym.scenarios import get_scenario, paper_wall

    sc = get_scenario("paper-fig7")
    params = dict(sc.law_params) if law in ("turn", "turn_follow") else {}
    rows, trajs = [], []
    for seed, (y, x0, x1) in zip(seeds, _fig7_walls(seeds)):
        r, t = evaluate(law, ENV_2D, {**sc.settings, "field": paper_wall(y, x0, x1)}, seeds=[seed],
                        law_params=params, record=True)
        rows += r
        trajs += t if record else []
    return rows, trajs


def _family_runs(law: str, draw: int, n: int) -> list:
    from radar_avoid_gym.evaluation import evaluate
    from radar_avoid_gym.scenarios import PAPER_DT, PAPER_FLIGHT_TIME

    rows = []
    for i, case in enumerate(wall_family(draw, n)):
        kw = {"field": case.world, "start": case.start, "goal": case.goal, "dt": PAPER_DT,
              "max_flight_time": PAPER_FLIGHT_TIME}
        rows += evaluate(law, ENV_2D, kw, seeds=[i])
    return rows


def _forest_runs(law: str, scenario: str, seeds: Sequence[int]) -> list:
    from radar_avoid_gym.evaluation import evaluate

    return evaluate(law, ENV_2D, {"scenario": scenario}, seeds=list(seeds), num_envs=len(seeds))


def _cell(rows: Sequence[Any]) -> str:
    n = len(rows)
    ok, col = sum(r.success for r in rows), sum(r.collision for r in rows)
    ok_t = [r.time_s for r in rows if r.success]
    return f"{ok}/{n} / {col}" + (f" / {np.median(ok_t):.0f}" if ok_t else " / -")


def _plot_fig7(path: Path, runs: Sequence[tuple[str, Any]]) -> None:
    from radar_avoid_gym.figures import _figure
    from radar_avoid_gym.render import plot_trajectory
    from radar_avoid_gym.render.geometry import pad_window, points_window
    from radar_avoid_gym.render.style import policy_color

    fig, (ax,) = _figure(8.5, 6.5)
    pts = np.vstack([t.positions[:, :2] for _, t in runs] + [runs[0][1].start[None, :2], runs[0][1].goal[None, :2]])
    window = pad_window(points_window(pts), 8.0)
    for k, (law, t) in enumerate(runs):
        r = t.result
        what = "goal reached" if r.success else ("collision" if r.collision else "time-out")
        plot_trajectory(ax, t.frame(radar_range=15.0), window=window, obstacles=(k == 0), endpoints=(k == 0),
                        color=policy_color(law), label=f"{law}: {what} at {r.time_s:.0f} s", set_limits=(k == 0))
    ax.plot([], [], "s", mfc="none", mec="#333333", label="start")
    ax.plot([], [], "*", color="#2a9d3f", ms=10, label="goal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("paper-fig7 (seed 0: wall shifted as in the claims), dt 0.01 s, 100 s", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def run_study(out: Path, seeds: Sequence[int] = tuple(range(20)), family_n: int = 20,
              laws: Sequence[str] = STUDY_LAWS) -> str:
    """Run every set for every law, write ``wall_follow.md`` and ``wall_follow_fig7.png`` under ``out``.

    Sets: fig. 7 (the preset's 40 m wall shifted per seed by the claims' +-5 m, 100 s), the wall
    family's tuning and held-out draws (``family_n`` walls each, dt 0.01 s, 100 s), and the
    forest of figs. 5/6 (one field per seed, the same for both presets). Returns the markdown.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in seeds]
    table: dict[str, dict[str, str]] = {}
    picture: list[tuple[str, Any]] = []
    for law in laws:
        rows7, trajs7 = _fig7_runs(law, seeds, record=True)
        picture.append((law, trajs7[0]))
        table.setdefault(f"fig. 7 ({len(seeds)} seeds, wall shifted +-5 m)", {})[law] = _cell(rows7)
        for name, draw in (("tuning", TUNE_DRAW), ("held-out", HELD_OUT_DRAW)):
            key = f"wall family, {name} draw {draw} ({family_n} walls)"
            table.setdefault(key, {})[law] = _cell(_family_runs(law, draw, family_n))
        for sc in ("paper-fig5", "paper-fig6"):
            table.setdefault(f"{sc} forest ({len(seeds)} seeds)", {})[law] = _cell(_forest_runs(law, sc, seeds))
    lines = ["| set | " + " | ".join(f"`{law}`" for law in laws) + " |", "|---|" + "---|" * len(laws)]
    for key, cells in table.items():
        lines.append(f"| {key} | " + " | ".join(cells[law] for law in laws) + " |")
    md = ("Cells: success / collisions / median time to goal (s) over the successful runs.\n\n"
          + "\n".join(lines) + "\n")
    (out / "wall_follow.md").write_text(md)
    _plot_fig7(out / "wall_follow_fig7.png", picture)
    return md


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m radar_avoid_gym.baselines.wall_follow [--out DIR] [--quick]``."""
    ap = argparse.ArgumentParser(prog="python -m radar_avoid_gym.baselines.wall_follow",
                                 description="wall_follow (not the paper's) against turn and turn_follow: fig. 7, "
                                             "a seeded family of walls (tuning and held-out draws), the forest of figs. 5/6.")
    ap.add_argument("--out", default="out/wall_follow", help="output folder (default out/wall_follow)")
    ap.add_argument("--quick", action="store_true", help="3 seeds and 3 walls per set (a smoke run)")
    args = ap.parse_args(argv)
    n = 3 if args.quick else 20
    print(run_study(Path(args.out), seeds=range(n), family_n=n))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
