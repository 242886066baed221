"""A picture of every field generator, seen from above: ``gallery_<field>.png``.

Each field of :data:`~radar_avoid_gym.fields.GENERATORS` is generated in the env it belongs to
(``RadarAvoid2D-v0`` where the generator has a 2D form, else ``RadarAvoid3D-v0``) with its
default options and one seed, and one episode of a reactive law is flown through it with the
evaluation harness (:func:`radar_avoid_gym.evaluation.rollout`). The picture is the top view
(x east, y north, metres) of :func:`radar_avoid_gym.render.plot_trajectory`: the obstacles
(grey; moving ones amber with an arrow to where each is 1 s later), start and goal, the path
flown and, at the end of the flight, the vehicle with its velocity and radar sector. The title
names the field, the env, the law and the outcome.

Run it from the command line (the documentation's gallery is made this way)::

    python -m radar_avoid_gym.render.gallery --out docs/pictures

Needs the ``render`` extra (matplotlib). Drawing never touches :mod:`matplotlib.pyplot`.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from radar_avoid_gym.render._backend import require_matplotlib

__all__ = ["LAW_BY_DIM", "GalleryItem", "gallery_items", "main", "render_field", "write_gallery"]

#: The law flown in the pictures, per dimension (the bench's best law on most of its fields).
LAW_BY_DIM = {2: "safe", 3: "turn"}

#: Bounds of the picture's size (inches) and resolution (dots per inch).
SIZE_IN_RANGE = (2.0, 20.0)
DPI_RANGE = (30, 300)
#: Largest seed (numpy seeds are below 2**32).
MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class GalleryItem:
    """One picture of the gallery: the field ``field`` in the env ``env_id``, flown by ``law``."""

    field: str
    env_id: str
    law: str

    @property
    def filename(self) -> str:
        """``gallery_<field>.png``."""
        return f"gallery_{self.field}.png"


def gallery_items(fields: Sequence[str] | None = None) -> list[GalleryItem]:
    """The pictures to draw, one per field name (default: every generator, in registry order).

    :param fields: field names out of :data:`~radar_avoid_gym.fields.GENERATORS`.
    :raises ValueError: for an unknown field name.
    """
    from radar_avoid_gym.fields import FIELD_DIMS, GENERATORS

    names = list(GENERATORS) if fields is None else list(fields)
    if not names:
        raise ValueError("fields must name at least one field; allowed names: " + ", ".join(GENERATORS))
    items = []
    for name in names:
        if name not in GENERATORS:
            raise ValueError(f"fields: unknown field {name!r}; allowed names: {', '.join(GENERATORS)}")
        dim = 2 if 2 in FIELD_DIMS[name] else 3
        items.append(GalleryItem(field=name, env_id=f"RadarAvoid{dim}D-v0", law=LAW_BY_DIM[dim]))
    return items


def _check(value: float, name: str, lo: float, hi: float) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or not lo <= value <= hi
    ):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    return float(value)


def _outcome(row) -> str:
    if row.success:
        return f"goal reached in {row.time_s:.0f} s"
    if row.collision:
        return f"collision after {row.time_s:.0f} s"
    return f"time-out after {row.time_s:.0f} s"


def render_field(item: GalleryItem, path: str | Path, *, seed: int = 0, size_in: float = 6.0, dpi: int = 100) -> dict:
    """Fly ``item.law`` through ``item.field`` (seed ``seed``) and save the top view to ``path`` (PNG).

    :param seed: the episode's seed (field and law), in [0, 2**32 - 1].
    :param size_in: width and height of the figure, inches, in [2, 20].
    :param dpi: resolution, dots per inch, in [30, 300] (the PNG is about ``size_in * dpi`` pixels wide).
    :returns: the episode's summary: field, env, law, seed, success, collision, time (s), path (m), file.
    :raises ValueError: for a parameter out of range.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    size_in = _check(size_in, "size_in", *SIZE_IN_RANGE)
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise ValueError(f"dpi must be an integer in [{DPI_RANGE[0]}, {DPI_RANGE[1]}], got {dpi!r}")
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    import radar_avoid_gym  # noqa: F401  (registers the ids)
    from radar_avoid_gym.baselines import env_config, make_policy
    from radar_avoid_gym.evaluation import make_env, rollout
    from radar_avoid_gym.render import plot_trajectory

    kwargs = {"field": item.field}
    env = make_env(item.env_id, kwargs)
    try:
        policy = make_policy(item.law, env, seed=seed)
        row, traj = rollout(policy, env, seed, env_id=item.env_id, env_kwargs=kwargs, record=True)
        cfg = env_config(env)
    finally:
        env.close()
    assert traj is not None  # (record=True)
    frame = traj.frame(
        radar_range=cfg.radar.range,
        radar_fov_deg=cfg.radar.fov_deg,
        goal_radius=cfg.task.goal_radius,
        vehicle_radius=cfg.vehicle.radius,
    )
    fig = Figure(figsize=(size_in, size_in), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.12, 0.09, 0.84, 0.8))
    plot_trajectory(ax, frame, view="top", vehicle=True, radar=True, label=f"law {item.law}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"field '{item.field}' ({item.env_id}, top view)\nlaw {item.law}, seed {seed}: {_outcome(row)}", fontsize=9
    )
    fig.savefig(Path(path), dpi=dpi)
    return {
        "field": item.field,
        "env_id": item.env_id,
        "law": item.law,
        "seed": seed,
        "success": bool(row.success),
        "collision": bool(row.collision),
        "time_s": float(row.time_s),
        "path_m": float(row.path_length),
        "file": str(path),
    }


def write_gallery(
    out: str | Path, fields: Sequence[str] | None = None, *, seed: int = 0, size_in: float = 6.0, dpi: int = 100
) -> list[dict]:
    """Write ``gallery_<field>.png`` for every field (see :func:`gallery_items`) into the folder ``out``.

    :returns: one summary per picture (see :func:`render_field`).
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    return [
        render_field(item, folder / item.filename, seed=seed, size_in=size_in, dpi=dpi)
        for item in gallery_items(fields)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m radar_avoid_gym.render.gallery [--out DIR] [--fields NAME ...] [--seed S] [--dpi D]``."""
    p = argparse.ArgumentParser(prog="python -m radar_avoid_gym.render.gallery", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/pictures", help="folder of the pictures (default docs/pictures)")
    p.add_argument("--fields", nargs="+", default=None, help="field names (default: every generator)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    p.add_argument("--size", type=float, default=6.0, help="figure width and height, inches (default 6)")
    p.add_argument("--dpi", type=int, default=100, help="dots per inch (default 100)")
    a = p.parse_args(argv)
    try:
        rows = write_gallery(a.out, a.fields, seed=a.seed, size_in=a.size, dpi=a.dpi)
    except ValueError as e:
        p.exit(2, f"{p.prog}: error: {e}\n")
    for r in rows:
        what = "success" if r["success"] else ("collision" if r["collision"] else "time-out")
        print(f"{r['field']:10s} {r['env_id']:16s} law={r['law']:6s} {what:9s} {r['time_s']:6.1f} s -> {r['file']}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
