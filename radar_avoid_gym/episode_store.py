"""Evaluated episodes and their trajectories in a data-only file (``.npz`` read without pickle).

The figures' cache (``radar-avoid figures``) keeps each batch of episodes in one file so that an
interrupted run resumes. A cache folder may come from someone else, so the file holds only data:
numpy arrays (``np.load(..., allow_pickle=False)``) and one JSON document with the episode rows,
the trajectories' scalar fields and their obstacles, each obstacle as its primitive's name (one of
:data:`PRIMITIVES`) and fields, rebuilt through that primitive's validating constructor. Nothing in
the file is code, and a malformed file raises :class:`~radar_avoid_gym.jsonio.RecordError`
(a ``ValueError``) naming it, so the cache can recompute it.

A trajectory with moving obstacles adds the arrays ``moving_ref`` (T+1, n, 3) and
``moving_velocity`` (T+1, n, d) and, in its JSON entry, ``moving_shapes`` (their primitives at
step 0, as the obstacles are stored); one without them is written exactly as before, and files
written before moving obstacles existed read as trajectories without any.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile
from pathlib import Path
from typing import Any, Union

import numpy as np

from .evaluation import EpisodeResult, Trajectory
from .geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from .jsonio import RecordError, expect_dict, expect_int, expect_list, expect_str, parse_json

__all__ = ["PRIMITIVES", "FORMAT", "save_episodes", "load_episodes", "shape_to_data", "shape_from_data"]

FORMAT = "radar-avoid-gym/episodes/1"
#: the obstacle primitives a file may name
PRIMITIVES = {c.__name__: c for c in (Circle, Segment, Polygon, Sphere, Capsule, Cylinder, Box)}
_ARRAYS = (
    "times",
    "positions",
    "velocities",
    "accelerations",
    "actions",
    "clearance",
    "start",
    "goal",
    "bounds",
    "radar_axis",
    "radar_ranges",
    "moving_ref",
    "moving_velocity",
)
#: the arrays of a trajectory with moving obstacles (all of them, or none)
_MOVING_ARRAYS = {"moving_ref", "moving_velocity"}
#: the primitives a moving obstacle may be, per dimension
_MOVING_KINDS = {2: (Circle, Segment), 3: (Sphere, Capsule)}
_REQUIRED = {"times", "positions", "velocities", "accelerations", "actions", "clearance", "start", "goal"}
_RESULT_FIELDS = {f.name: f.type for f in dataclasses.fields(EpisodeResult)}
#: EpisodeResult fields added after the first stores were written (a row without them takes their defaults)
_ADDED_FIELDS = frozenset({"vehicle", "vehicle_collision"})
#: the most trajectories and episodes one file holds (a figure's batch has at most a few hundred)
MAX_EPISODES = 100_000


def shape_to_data(shape: Any) -> dict:
    """``{"kind": name, **fields}`` of an obstacle primitive (tuples become lists)."""
    kind = type(shape).__name__
    if kind not in PRIMITIVES:
        raise TypeError(f"not an obstacle primitive: {shape!r:.80}")
    return {"kind": kind, **{f.name: _plain(getattr(shape, f.name)) for f in dataclasses.fields(shape)}}


def shape_from_data(data: Any, what: str) -> Any:
    """The primitive of :func:`shape_to_data`'s output, through its validating constructor."""
    d = dict(expect_dict(data, what))
    kind = expect_str(d.pop("kind", None), what, "kind", allowed=PRIMITIVES)
    cls = PRIMITIVES[kind]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise RecordError(f"{what}: {kind} has no field(s) {', '.join(map(repr, unknown))}")
    try:
        return cls(**{k: _tuples(v) for k, v in d.items()})
    except (TypeError, ValueError) as e:
        raise RecordError(f"{what}: {e}") from None


def _plain(v: Any) -> Any:
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _tuples(v: Any) -> Any:
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def _row_data(r: EpisodeResult) -> dict:
    return {k: (None if isinstance(v, float) and v != v else v) for k, v in dataclasses.asdict(r).items()}


def _row_from(data: Any, what: str) -> EpisodeResult:
    d = expect_dict(data, what)
    if not set(_RESULT_FIELDS) - _ADDED_FIELDS <= set(d) <= set(_RESULT_FIELDS):
        raise RecordError(
            f"{what} must have exactly the fields {', '.join(sorted(_RESULT_FIELDS))} (a store "
            f"written before {', '.join(sorted(_ADDED_FIELDS))} existed may lack those)"
        )
    out = {}
    for k, v in d.items():
        t = str(_RESULT_FIELDS[k])
        if t == "bool":
            if not isinstance(v, bool):
                raise RecordError(f"{what}: {k!r} must be true or false, got {v!r:.40}")
        elif t == "int":
            expect_int(v, what, k, 0)
        elif t == "Optional[int]":
            if v is not None:
                expect_int(v, what, k, 0)
        elif t == "float":
            if v is None:
                v = float("nan")
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                raise RecordError(f"{what}: {k!r} must be a number or null, got {v!r:.40}")
            v = float(v)
        else:
            expect_str(v, what, k)
        out[k] = v
    return EpisodeResult(**out)


def _moving_from(entry: dict, arrs: dict, dim: int, what: str) -> tuple:
    """The moving obstacles' step-0 primitives of a trajectory entry, its moving arrays checked."""
    data = entry.get("moving_shapes")
    present = _MOVING_ARRAYS & set(arrs)
    if data is None and not present:
        return ()
    if data is None or present != _MOVING_ARRAYS:
        raise RecordError(f"{what}: 'moving_shapes' and the arrays {', '.join(sorted(_MOVING_ARRAYS))} come together")
    shapes = tuple(
        shape_from_data(s, f"{what}: moving_shapes[{j}]")
        for j, s in enumerate(expect_list(data, what, "moving_shapes", 1_000_000))
    )
    for j, s in enumerate(shapes):
        if not isinstance(s, _MOVING_KINDS[dim]):
            raise RecordError(f"{what}: moving_shapes[{j}] is a {type(s).__name__}, not a moving obstacle of {dim}D")
    steps = len(arrs["positions"])
    ref, vel = arrs["moving_ref"], arrs["moving_velocity"]
    if ref.shape != (steps, len(shapes), 3) or vel.shape != (steps, len(shapes), dim):
        raise RecordError(
            f"{what}: moving_ref must be ({steps}, {len(shapes)}, 3) and moving_velocity "
            f"({steps}, {len(shapes)}, {dim}), got {ref.shape} and {vel.shape}"
        )
    if not (np.all(np.isfinite(ref)) and np.all(np.isfinite(vel))):
        raise RecordError(f"{what}: moving_ref and moving_velocity must be finite")
    return shapes


def save_episodes(path: Union[str, Path], key: str, rows: list, trajectories: list) -> Path:
    """Write ``(key, rows, trajectories)`` (the figures' job output) to ``path`` (an ``.npz``), atomically."""
    from .atomic import atomic_write_bytes

    arrays: dict[str, Any] = {}
    trajs = []
    for i, t in enumerate(trajectories):
        entry: dict[str, Any] = {
            "dim": int(t.dim),
            "shapes": [shape_to_data(s) for s in t.shapes],
            "result": _row_data(t.result) if t.result is not None else None,
            "arrays": [n for n in _ARRAYS if getattr(t, n) is not None],
        }
        if t.moving_shapes:
            entry["moving_shapes"] = [shape_to_data(s) for s in t.moving_shapes]
        else:  # nothing moves: written exactly as before moving obstacles existed
            entry["arrays"] = [n for n in entry["arrays"] if n not in _MOVING_ARRAYS]
        for n in entry["arrays"]:
            arrays[f"t{i}_{n}"] = np.asarray(getattr(t, n), dtype=np.float64)
        trajs.append(entry)
    doc = {"format": FORMAT, "key": key, "rows": [_row_data(r) for r in rows], "trajectories": trajs}
    arrays["doc"] = np.array(json.dumps(doc, allow_nan=False))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def load_episodes(path: Union[str, Path]) -> tuple[str, list, list]:
    """``(key, rows, trajectories)`` from a file of :func:`save_episodes`; nothing is unpickled.

    :raises RecordError: the file is not such a file or a field is malformed (the message names it).
    """
    what = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "doc" not in files:
                raise RecordError(f"{what} holds no episode record")
            doc_arr = z["doc"]
            if doc_arr.dtype.kind != "U" or doc_arr.shape != ():
                raise RecordError(f"{what}: its record is not a text")
            doc = expect_dict(parse_json(str(doc_arr), what), what)
            if doc.get("format") != FORMAT:
                raise RecordError(f"{what} is not a {FORMAT} file")
            key = expect_str(doc.get("key"), what, "key")
            rows = [
                _row_from(r, f"{what}: rows[{i}]")
                for i, r in enumerate(expect_list(doc.get("rows"), what, "rows", MAX_EPISODES))
            ]
            trajs = []
            for i, e in enumerate(expect_list(doc.get("trajectories"), what, "trajectories", MAX_EPISODES)):
                w = f"{what}: trajectories[{i}]"
                e = expect_dict(e, w)
                names = expect_list(e.get("arrays"), w, "arrays", len(_ARRAYS))
                if not set(names) <= set(_ARRAYS) or not _REQUIRED <= set(names):
                    raise RecordError(f"{w}: 'arrays' must name {', '.join(sorted(_REQUIRED))} and only {_ARRAYS}")
                arrs: dict[str, Any] = {}
                for n in names:
                    if f"t{i}_{n}" not in files:
                        raise RecordError(f"{w}: array {n!r} is missing")
                    a = z[f"t{i}_{n}"]
                    if a.dtype != np.float64:
                        raise RecordError(f"{w}: array {n!r} must be float64, got {a.dtype}")
                    arrs[n] = a
                shapes = tuple(
                    shape_from_data(s, f"{w}: shapes[{j}]")
                    for j, s in enumerate(expect_list(e.get("shapes"), w, "shapes", 10_000_000))
                )
                result = None if e.get("result") is None else _row_from(e["result"], f"{w}: result")
                dim = expect_int(e.get("dim"), w, "dim", 2, 3)
                moving = _moving_from(e, arrs, dim, w)
                trajs.append(
                    Trajectory(
                        shapes=shapes,
                        dim=dim,
                        result=result,
                        moving_shapes=moving,
                        **{n: arrs.get(n) for n in _ARRAYS},  # type: ignore[arg-type]
                    )
                )
    except (OSError, zipfile.BadZipFile, EOFError) as e:
        raise RecordError(f"{what} is not a readable episode file ({type(e).__name__}: {e})") from None
    except ValueError as e:  # np.load: "Object arrays cannot be loaded when allow_pickle=False", a bad header, ...
        if isinstance(e, RecordError):
            raise
        raise RecordError(f"{what} is not a data-only episode file ({e})") from None
    return key, rows, trajs
