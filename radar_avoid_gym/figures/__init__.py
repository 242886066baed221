"""Reproduce the paper's simulation section in its own settings, and answer what it leaves open.

``main(out_dir, seeds=..., quick=False)`` (wired to ``radar-avoid figures --out DIR``) runs the
presets of :mod:`radar_avoid_gym.scenarios` (point trees, dt = 0.01 s, 100 s of flight) with the
scripted laws of :mod:`radar_avoid_gym.baselines` through :func:`radar_avoid_gym.evaluation.play`
(the vector env batches the seeds of a generated field) and draws through
:mod:`radar_avoid_gym.render`. It writes into ``out_dir``:

* ``fig5.png`` .. ``fig11.png`` -- the paper's figures: ``paper-fig5`` (random law) and
  ``paper-fig6`` (right turn, gamma 90 deg) on the same forest of points; ``paper-fig7`` (the
  right turn and the random law at the 40 m wall); ``paper-fig8`` (perpendicular law, gamma
  40 deg, sparse 3D field, with the radar cone) and its position, velocity and commanded
  acceleration histories (9-11). Each figure shows one seed, named in its title with its
  outcome; every metric uses every seed.
* ``claims.md`` / ``.csv`` / ``.json`` -- every claim of the paper with its metric over the seeds
  (>= 20 in the full run), a 95 % interval (Wilson for rates, bootstrap for medians), the
  criterion of :data:`CRITERIA` (fixed before any run), holds / does not hold, and for a claim
  that does not hold its reason with the number behind it.
* ``wall_map.png`` / ``wall_map.md`` -- turn-law success against the wall's extent past the
  crossing and the goal's bearing off the wall normal, paper's ``turn`` and the variant
  ``turn_follow``, with the rest-point boundary ``E* = d_g (tan(beta) - cot(phi*))``,
  ``sin(phi*) = v_mag / v_max``, drawn.
* ``control_rate.png`` / ``control_rate.md`` -- success, collisions and minimum clearance of the
  random and turn laws (and their variants) against dt in 0.005..0.1 s in the forest of 0.25 m
  trees, with the period-2 cycle speed :func:`cycle_speed` against v_min.
* ``density.png`` / ``density.md`` -- success against forest density for point trees and 0.25 m
  trees per 2D law (trees/m^2), and against the 3D ``mixed`` density scale (1 = the generator's
  reference counts per m^2; fig. 8's sparse field is 0.5).
The full run uses 20 seeds per claim and 10 per study cell (``seeds[:len(seeds) // 2]``).

* ``episodes.csv`` (every episode row) and ``decision_times.csv`` (mean decision time per step
  and vehicle of each law, a benchmark printout of this machine, not a test).

``quick=True`` is the CI size: 3 seeds and a reduced grid for every study (the figure scenarios
keep the presets). Every plot (:mod:`.plots`) draws each policy in one colour, marker and line style
(:func:`.style.policy_style`; the project's non-paper variants dashed), with one legend right of the
panels, units on every axis and rates in percent with their 95 % interval.

Modules: :mod:`.jobs` (batches of episodes, their cache, the study grids), :mod:`.claims` (criteria,
intervals, verdicts), :mod:`.tables` (study rows, CSV and markdown), :mod:`.plots` (the pictures),
:mod:`.style` (policy styles, legend and axes), :mod:`.theory` (closed forms), :mod:`.runner` (:func:`main`).
"""

from __future__ import annotations

# ruff: noqa: F401  (this package re-exports the names of its modules)
from radar_avoid_gym.figures.claims import (
    CRITERIA,
    NEAR_WALL,
    Claim,
    _claims_markdown,
    _near_time,
    _obstacle_kind,
    _rate,
    _rate_ci,
    bootstrap_median,
    evaluate_claims,
    failure_modes,
)
from radar_avoid_gym.figures.jobs import (
    DEFAULT_SEEDS,
    ENV_2D,
    ENV_3D,
    QUICK_SEEDS,
    WALL_SHIFT,
    Grids,
    Job,
    _fig7_walls,
    _job_file,
    _run,
    _run_all,
    _run_cached,
    _wall_cells,
    build_jobs,
    grids,
)
from radar_avoid_gym.figures.plots import (
    _dt_ticks,
    _figure,
    _legend_below,
    _legend_outside,
    _outcome,
    _plot_2d,
    _plot_3d,
    _plot_density,
    _plot_history,
    _plot_rates,
    _plot_wall_map,
    _seen_step,
    _style,
    density_figure,
    history_figure,
    rates_figure,
    save_figure,
    success_vs_density_figure,
    trajectory_2d_figure,
    trajectory_3d_figure,
    wall_map_figure,
)
from radar_avoid_gym.figures.runner import FiguresReport, _by_seed, _pick, main
from radar_avoid_gym.figures.style import PolicyStyle, policy_style, policy_styles
from radar_avoid_gym.figures.tables import (
    _grid_markdown,
    _group,
    _rates_markdown,
    _wall_markdown,
    _wall_table,
    _write_csv,
    density_markdown,
)
from radar_avoid_gym.figures.theory import (
    TURN_FRACTION,
    V_MIN,
    cycle_angle,
    cycle_speed,
    rest_angle_deg,
    rest_extent,
)
from radar_avoid_gym.stats import wilson

__all__ = [
    "CRITERIA",
    "Claim",
    "FiguresReport",
    "PolicyStyle",
    "bootstrap_median",
    "cycle_angle",
    "cycle_speed",
    "evaluate_claims",
    "failure_modes",
    "main",
    "policy_style",
    "policy_styles",
    "rest_angle_deg",
    "rest_extent",
    "wilson",
]
