"""Crash-safe checkpoints of a training run, the run's identity, and resuming.

A checkpoint of ``N`` steps in ``OUT/checkpoints/`` is three files, each written to a
temporary name and renamed into place, in this order:

* ``rl_model_<N>_steps.zip`` -- the SB3 model;
* ``rl_model_vecnormalize_<N>_steps.json`` -- the VecNormalize statistics (:mod:`.normstats`),
  when the run normalises;
* ``rl_model_<N>_steps.json`` -- the record, written last: the sha256 and size of the two
  files above, the evaluation history up to ``N``, the best mean reward so far, the
  curriculum state. A checkpoint without its record is incomplete (killed while written).

:func:`find_resumable` takes the newest checkpoint whose record, model and statistics are all
present and intact and whose model loads; it skips broken ones (a 0-byte zip, missing
statistics) and, when none is usable, raises :class:`ResumeError` naming what is missing in each.

``OUT/run.json`` holds the run's identity (algo, env id and kwargs, seed, n_envs, shield, frame
stack, curriculum, normalisation, hyperparameters); :func:`check_identity` refuses an ``--out``
that holds another run, and ``OUT/sessions.json`` the wall time of every session (a killed
session counts up to its last heartbeat), so that resumed runs sum their wall time.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from radar_avoid_gym.atomic import atomic_save, atomic_write_json

RECORD_FORMAT = "radar-avoid-gym/checkpoint/1"
RUN_FORMAT = "radar-avoid-gym/run/1"
_ZIP = re.compile(r"rl_model_(\d+)_steps\.zip$")
#: files and folders of a run that ``--force`` removes before starting over
RUN_ARTIFACTS = ("checkpoints", "eval", "model.zip", "best_model.zip", "vecnormalize.json", "vecnormalize.pkl",
                 "train_meta.json", "curriculum.json", "run.json", "sessions.json")


class ResumeError(ValueError):
    """``--resume`` found no checkpoint that loads completely (the message says what is missing)."""


class RunMismatchError(ValueError):
    """The output folder holds another run (or this run, without ``--resume``)."""


def _sha256(p: Path) -> str:
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def paths(out: Path, steps: int) -> dict[str, Path]:
    d = Path(out) / "checkpoints"
    return {"model": d / f"rl_model_{steps}_steps.zip", "stats": d / f"rl_model_vecnormalize_{steps}_steps.json",
            "record": d / f"rl_model_{steps}_steps.json"}


def save_checkpoint(out: Path, model: Any, vecnormalize: Any, record: dict) -> Path:
    """Write a checkpoint at ``model.num_timesteps`` (see the module doc); returns the record's path."""
    from .normstats import save_stats

    steps = int(model.num_timesteps)
    p = paths(out, steps)
    p["model"].parent.mkdir(parents=True, exist_ok=True)
    atomic_save(p["model"], model.save)
    files = {"model": {"name": p["model"].name, "sha256": _sha256(p["model"]), "size": p["model"].stat().st_size}}
    if vecnormalize is not None:
        save_stats(vecnormalize, p["stats"])
        files["stats"] = {"name": p["stats"].name, "sha256": _sha256(p["stats"]), "size": p["stats"].stat().st_size}
    atomic_write_json(p["record"], {"format": RECORD_FORMAT, "steps": steps, "files": files, **record}, indent=1)
    return p["record"]


@dataclass
class Checkpoint:
    steps: int
    model: Path
    stats: Optional[Path]
    record: dict = field(default_factory=dict)


def candidates(out: Path) -> list[int]:
    """Step counts of the checkpoint zips in ``out/checkpoints``, newest first."""
    d = Path(out) / "checkpoints"
    steps = [int(m.group(1)) for f in d.glob("rl_model_*_steps.zip") if (m := _ZIP.search(f.name))]
    return sorted(steps, reverse=True)


def inspect(out: Path, steps: int, normalize: bool) -> tuple[Optional[Checkpoint], str]:
    """The checkpoint of ``steps`` if its files are complete and intact, else (None, what is wrong)."""
    p = paths(out, steps)
    if not p["record"].exists():
        return None, f"{p['record'].name} is missing (the checkpoint was not completely written)"
    try:
        rec = json.loads(p["record"].read_text())
    except (OSError, ValueError) as e:
        return None, f"{p['record'].name} is unreadable ({e})"
    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT or rec.get("steps") != steps:
        return None, f"{p['record'].name} is not a checkpoint record of {steps} steps"
    files = rec.get("files") or {}
    need = ["model"] + (["stats"] if normalize else [])
    for k in need:
        want = files.get(k)
        f = p[k]
        if not want:
            return None, f"{p['record'].name} lists no {k} file"
        if not f.exists():
            return None, f"{f.name} is missing"
        if f.stat().st_size != want.get("size") or _sha256(f) != want.get("sha256"):
            return None, f"{f.name} does not match its record (truncated or changed)"
    return Checkpoint(steps, p["model"], p["stats"] if normalize else None, rec), ""


def find_resumable(out: Path, normalize: bool, load: Callable[[Checkpoint], Any]) -> tuple[Checkpoint, Any, list[str]]:
    """The newest complete checkpoint and ``load(checkpoint)``'s result; the reasons older ones were skipped.

    :raises ResumeError: no checkpoint at all, or none that is complete and loads.
    """
    steps = candidates(out)
    if not steps:
        raise ResumeError(f"nothing to resume: {Path(out) / 'checkpoints'} holds no checkpoint "
                          "(start without --resume)")
    skipped = []
    for n in steps:
        ck, why = inspect(out, n, normalize)
        if ck is not None:
            try:
                return ck, load(ck), skipped
            except Exception as e:  # noqa: BLE001 - a broken file of any kind: try the previous checkpoint
                why = f"{ck.model.name} does not load ({type(e).__name__}: {e})"
        skipped.append(f"{n} steps: {why}")
    raise ResumeError("no checkpoint in " + str(Path(out) / "checkpoints") + " loads completely with its statistics: "
                      + "; ".join(skipped))


# ----------------------------------------------------------------------------------- identity
def read_identity(out: Path) -> Optional[dict]:
    p = Path(out) / "run.json"
    if not p.exists():
        return None
    try:
        data = json.loads(p.read_text())
    except ValueError:
        return {"unreadable": True}
    return data.get("identity") if isinstance(data, dict) else {"unreadable": True}


def _norm(x: Any) -> Any:
    return json.loads(json.dumps(x, sort_keys=True, default=str))


def check_identity(out: Path, identity: dict, resume: bool, force: bool) -> None:
    """Refuse an ``out`` that holds another run, or this run without ``resume`` (unless ``force``).

    With ``force`` the previous run's files (:data:`RUN_ARTIFACTS`) are removed first.
    """
    out = Path(out)
    old = read_identity(out)
    has_run = old is not None or (out / "train_meta.json").exists() or bool(candidates(out))
    if not has_run:
        return
    if force:
        for name in RUN_ARTIFACTS:
            p = out / name
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        return
    new = _norm(identity)
    if old is None:
        raise RunMismatchError(f"{out} holds a training run without run.json (an older version or another tool); "
                               "use another --out, or --force to replace it")
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = ", ".join(f"{k}: {old.get(k)!r} there, {new.get(k)!r} now" for k in diff[:4])
        raise RunMismatchError(f"{out} holds a different run ({detail}); use another --out, or --force to replace it")
    if not resume and candidates(out):
        raise RunMismatchError(f"{out} already holds this run; --resume to continue it, or --force to start over")


def write_identity(out: Path, identity: dict) -> None:
    atomic_write_json(Path(out) / "run.json", {"format": RUN_FORMAT, "identity": _norm(identity)}, indent=1)


# ----------------------------------------------------------------------------------- sessions
def read_sessions(out: Path) -> list[dict]:
    p = Path(out) / "sessions.json"
    try:
        data = json.loads(p.read_text())
        return [s for s in data if isinstance(s, dict)] if isinstance(data, list) else []
    except (OSError, ValueError):
        return []


def write_sessions(out: Path, sessions: list[dict]) -> None:
    atomic_write_json(Path(out) / "sessions.json", sessions, indent=1)
