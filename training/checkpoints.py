"""Crash-safe checkpoints of a training run, the run's identity, and resuming.

A checkpoint of ``N`` steps in ``OUT/checkpoints/`` is three files, each written to a
temporary name and renamed into place, in this order:

* ``rl_model_<N>_steps.zip`` -- the SB3 model;
* ``rl_model_vecnormalize_<N>_steps.json`` -- the VecNormalize statistics (:mod:`.normstats`),
  when the run normalises;
* ``rl_model_replay_buffer_<N>_steps.npz`` -- the filled part of the replay buffer (SAC, TD3), as
  data (:func:`save_replay_buffer`; read with ``allow_pickle=False``), so that a resumed run
  continues with the transitions it had;
* ``rl_model_<N>_steps.json`` -- the record, written last: the sha256 and size of the two
  files above, the model record (:mod:`.modelio`: what ``--resume`` loads the zip by, without
  unpickling), the evaluation history up to ``N``, the best mean reward so far, the
  curriculum state. A checkpoint without its record is incomplete (killed while written).

:func:`find_resumable` takes the newest checkpoint whose record, model and statistics are all
present and intact and whose model loads; it skips broken ones (a 0-byte zip, missing
statistics, a record that :func:`validate_record` refuses: a missing evaluation history, a
curriculum stage outside this run's stages, ...) and, when none is usable, raises
:class:`ResumeError` naming what is wrong in each. Every record is read with
:func:`radar_avoid_gym.jsonio.read_json` (bounded, data only).

``OUT/run.json`` holds the run's identity (algo, env id and kwargs, seed, n_envs, shield, frame
stack, curriculum, normalisation, hyperparameters); :func:`check_identity` refuses an ``--out``
that holds another run, and ``OUT/sessions.json`` the wall time of every session (a killed
session counts up to its last heartbeat), so that resumed runs sum their wall time. A start that
failed before its first checkpoint does not own its folder (:func:`owns_folder`): the next start
takes it over, and ``--resume`` there finds nothing to resume.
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
from radar_avoid_gym.jsonio import (
    RecordError,
    expect_bool,
    expect_dict,
    expect_float,
    expect_int,
    expect_keys,
    expect_list,
    expect_str,
    read_json,
)

from .modelio import model_record
from .normstats import save_stats

RECORD_FORMAT = "radar-avoid-gym/checkpoint/1"
RUN_FORMAT = "radar-avoid-gym/run/1"
_ZIP = re.compile(r"rl_model_(\d+)_steps\.zip$")
#: files and folders of a run that ``--force`` removes before starting over
RUN_ARTIFACTS = (
    "checkpoints",
    "eval",
    "model.zip",
    "model.json",
    "best_model.zip",
    "best_model.json",
    "vecnormalize.json",
    "vecnormalize.pkl",
    "train_meta.json",
    "curriculum.json",
    "run.json",
    "sessions.json",
    "rllib_checkpoint",
    "best_checkpoint",
)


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
    """The files of the checkpoint of ``steps`` in ``out/checkpoints``: model, statistics, replay buffer, record."""
    d = Path(out) / "checkpoints"
    return {
        "model": d / f"rl_model_{steps}_steps.zip",
        "stats": d / f"rl_model_vecnormalize_{steps}_steps.json",
        "replay_buffer": d / f"rl_model_replay_buffer_{steps}_steps.npz",
        "record": d / f"rl_model_{steps}_steps.json",
    }


#: the arrays of an SB3 replay buffer saved in a checkpoint (``next_observations`` is None with
#: ``optimize_memory_usage``, then not saved)
REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _replay_buffer(model: Any) -> Any:
    """The model's SB3 ``ReplayBuffer`` (SAC, TD3), or None (on-policy algorithms)."""
    rb = getattr(model, "replay_buffer", None)
    return rb if rb is not None and hasattr(rb, "observations") and hasattr(rb, "pos") else None


def save_replay_buffer(path: Path, model: Any) -> Optional[Path]:
    """Write the filled part of the model's replay buffer to ``path`` atomically, as data (``.npz``, no pickle).

    The filled part is the first ``pos`` rows (all ``buffer_size`` rows once the buffer has wrapped),
    with the write position and the wrapped flag. None (nothing written) for a model without one.
    SB3's own ``save_replay_buffer`` pickles the buffer object; a checkpoint stays loadable without
    unpickling (:func:`load_replay_buffer` reads it with ``allow_pickle=False``).
    """
    import numpy as np

    rb = _replay_buffer(model)
    if rb is None:
        return None
    n = rb.buffer_size if rb.full else rb.pos
    arrays = {k: getattr(rb, k)[:n] for k in REPLAY_ARRAYS if getattr(rb, k, None) is not None}
    atomic_save(path, lambda buf: np.savez(buf, pos=np.int64(rb.pos), full=np.bool_(rb.full), **arrays))
    return Path(path)


def load_replay_buffer(path: Path, model: Any) -> int:
    """Fill the model's (empty, same-shaped) replay buffer from a :func:`save_replay_buffer` file; returns the
    number of transitions restored (``pos``, or ``buffer_size`` once wrapped, times the buffer's ``n_envs``).

    :raises ValueError: the model has no replay buffer, or the file's arrays do not fit it (another
        buffer size, observation or action shape, dtype), naming the array.
    """
    import numpy as np

    rb = _replay_buffer(model)
    if rb is None:
        raise ValueError(f"{Path(path).name}: the model has no replay buffer to restore")
    with np.load(path, allow_pickle=False) as z:
        pos, full = int(z["pos"]), bool(z["full"])
        if not 0 <= pos < rb.buffer_size:
            raise ValueError(f"{Path(path).name}: write position {pos} outside the buffer of {rb.buffer_size} rows")
        n = rb.buffer_size if full else pos
        for k in REPLAY_ARRAYS:
            target = getattr(rb, k, None)
            if target is None:
                continue
            if k not in z.files:
                raise ValueError(f"{Path(path).name}: no {k!r} array for this model's replay buffer")
            a = z[k]
            if a.shape != (n, *target.shape[1:]) or a.dtype != target.dtype:
                raise ValueError(
                    f"{Path(path).name}: {k!r} is {a.dtype}{list(a.shape)}, the model's buffer needs "
                    f"{target.dtype}{[n, *target.shape[1:]]}"
                )
            target[:n] = a
    rb.pos, rb.full = pos, full
    return n * int(getattr(rb, "n_envs", 1))


def save_checkpoint(out: Path, model: Any, vecnormalize: Any, record: dict) -> Path:
    """Write a checkpoint at ``model.num_timesteps`` (see the module doc); returns the record's path.

    The record's ``"model"`` entry is the model record (:func:`.modelio.model_record`: algorithm,
    spaces, architecture, counters) that ``--resume`` checks the zip against; nothing is unpickled.
    """
    steps = int(model.num_timesteps)
    p = paths(out, steps)
    p["model"].parent.mkdir(parents=True, exist_ok=True)
    atomic_save(p["model"], model.save)
    files = {"model": {"name": p["model"].name, "sha256": _sha256(p["model"]), "size": p["model"].stat().st_size}}
    if vecnormalize is not None:
        save_stats(vecnormalize, p["stats"])
        files["stats"] = {"name": p["stats"].name, "sha256": _sha256(p["stats"]), "size": p["stats"].stat().st_size}
    if save_replay_buffer(p["replay_buffer"], model) is not None:  # SAC, TD3: resumed with the transitions seen
        rb = p["replay_buffer"]
        files["replay_buffer"] = {"name": rb.name, "sha256": _sha256(rb), "size": rb.stat().st_size}
    atomic_write_json(
        p["record"],
        {"format": RECORD_FORMAT, "steps": steps, "files": files, "model": model_record(model), **record},
        indent=1,
    )
    return p["record"]


#: the keys of a checkpoint record, and the largest counts one may hold
RECORD_KEYS = ("format", "steps", "files", "evaluations", "best_mean_reward", "curriculum", "field_mix")
#: keys a record may hold (older ones lack them): "model", the model record (checked by .modelio when loading)
OPTIONAL_RECORD_KEYS = ("model",)
EVAL_KEYS = ("timesteps", "results", "ep_lengths", "successes")
MAX_RECORD_STEPS = 10**12
MAX_HISTORY = 1_000_000
MAX_EPISODES = 100_000
_SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class RunShape:
    """What a checkpoint record of this run may hold: its curriculum stages and its field mix.

    :param curriculum_stages: the stages (generator options) of the run's curriculum; None: the run has none.
    :param field_mix: ``(name, number of stages)`` of the run's field mix; None: the run has none.
    """

    curriculum_stages: Optional[list] = None
    field_mix: Optional[tuple[str, int]] = None


def validate_record(
    rec: Any, steps: int, normalize: bool, shape: Optional[RunShape] = None, what: str = "checkpoint record"
) -> dict:
    """``rec`` if it is a complete checkpoint record of ``steps`` for a run of ``shape``.

    Checked: every key of :data:`RECORD_KEYS` (and no other), the format, the steps, the files
    (names, sha256, sizes), the evaluation history (equal lengths, timesteps rising up to
    ``steps``, finite rewards), ``best_mean_reward`` (a number, or null/-inf before the first evaluation), the curriculum (null for a
    run without one; else its stage within the run's stages, its options, the history) and
    the field mix (null without one; else the mix of the run, its stage in range, ...). Without
    ``shape`` the curriculum and field mix are checked for their form only.

    :raises RecordError: naming the record, the field and what is allowed.
    """
    expect_dict(rec, what)
    expect_keys(rec, what, OPTIONAL_RECORD_KEYS, required=RECORD_KEYS, note=" (it is not a complete checkpoint record)")
    if rec["format"] != RECORD_FORMAT:
        raise RecordError(f"{what}: 'format' must be {RECORD_FORMAT!r}, got {rec['format']!r:.80}")
    expect_int(rec["steps"], what, "steps", steps, steps)
    files = expect_dict(rec["files"], what, "files")
    expect_keys(files, f"{what}: 'files'", ("model", "stats", "replay_buffer"))
    names = paths(Path("."), steps)
    for k in ["model"] + (["stats"] if normalize else []):
        if k not in files:
            raise RecordError(f"{what} lists no {k} file")
    for k, entry in files.items():
        w = f"{what}: files.{k}"
        expect_dict(entry, w)
        expect_keys(entry, w, ("name", "sha256", "size"))
        expect_str(entry.get("name"), w, "name", allowed=[names[k].name])
        sha = expect_str(entry.get("sha256"), w, "sha256", max_len=64)
        if not _SHA256.fullmatch(sha):
            raise RecordError(f"{w}: 'sha256' must be 64 hex digits, got {sha!r:.80}")
        expect_int(entry.get("size"), w, "size", 0, 2**50)
    _check_evaluations(rec["evaluations"], steps, what)
    best = rec["best_mean_reward"]  # null: no evaluation yet (-inf, which strict JSON writes as null)
    if best is not None and not (
        isinstance(best, (int, float)) and not isinstance(best, bool) and best == float("-inf")
    ):
        expect_float(best, what, "best_mean_reward")
    _check_curriculum(rec["curriculum"], steps, what, shape)
    _check_field_mix(rec["field_mix"], what, shape)
    return rec


def validate_shared_record(
    rec: Any, steps: int, shape: Optional[RunShape] = None, what: str = "checkpoint record"
) -> dict:
    """``rec`` if its part shared by every backend is valid for ``steps`` (:func:`.backend.checkpoint_record`):
    ``steps``, the evaluation history, ``best_mean_reward``, the curriculum and the field mix, checked as in
    :func:`validate_record` (the RLlib backend's record; its files are RLlib's own).

    :raises RecordError: naming the record, the field and what is allowed.
    """
    expect_dict(rec, what)
    for k in ("steps", "evaluations", "best_mean_reward", "curriculum", "field_mix"):
        if k not in rec:
            raise RecordError(f"{what} has no {k!r} (it is not a complete checkpoint record)")
    expect_int(rec["steps"], what, "steps", steps, steps)
    _check_evaluations(rec["evaluations"], steps, what)
    best = rec["best_mean_reward"]
    if best is not None:
        expect_float(best, what, "best_mean_reward")
    _check_curriculum(rec["curriculum"], steps, what, shape)
    _check_field_mix(rec["field_mix"], what, shape)
    return rec


def _check_evaluations(ev: Any, steps: int, what: str) -> None:
    w = f"{what}: evaluations"
    expect_dict(ev, w)
    expect_keys(ev, w, (), required=EVAL_KEYS)
    ts = expect_list(ev["timesteps"], w, "timesteps", MAX_HISTORY)
    last = 0
    for t in ts:
        expect_int(t, w, "timesteps", last, steps)
        last = t
    n = len(ts)
    for k, check in (
        ("results", lambda x, k: expect_float(x, w, k)),
        ("ep_lengths", lambda x, k: expect_int(x, w, k, 0)),
        ("successes", lambda x, k: expect_bool(x, w, k)),
    ):
        rows = expect_list(ev[k], w, k, MAX_HISTORY)
        if len(rows) != n and not (k == "successes" and not rows):  # successes: empty when none were logged
            raise RecordError(f"{w}: {k!r} holds {len(rows)} entries for {n} timesteps")
        for r in rows:
            for x in expect_list(r, w, k, MAX_EPISODES):
                check(x, k)


def _check_curriculum(cur: Any, steps: int, what: str, shape: Optional[RunShape]) -> None:
    w = f"{what}: curriculum"
    stages = shape.curriculum_stages if shape is not None else None
    if cur is None:
        if stages is not None:
            raise RecordError(f"{w} is null, but this run has a curriculum of {len(stages)} stages")
        return
    expect_dict(cur, w)
    if shape is not None and stages is None:
        raise RecordError(f"{w} is set, but this run has no curriculum")
    expect_keys(cur, w, (), required=("stage", "options", "history"))
    hi = len(stages) - 1 if stages is not None else None
    expect_int(cur["stage"], w, "stage", 0, hi)
    expect_dict(cur["options"], w, "options")  # informative: a resumed run takes the options of its stage
    for h in expect_list(cur["history"], w, "history", MAX_HISTORY):
        hw = f"{w}: history entry"
        expect_dict(h, hw)
        expect_keys(h, hw, ("timesteps", "success_rate", "stage", "advanced"))
        expect_int(h.get("timesteps"), hw, "timesteps", 0, steps)
        expect_float(h.get("success_rate"), hw, "success_rate", 0.0, 1.0)
        expect_int(h.get("stage"), hw, "stage", 0, hi)
        expect_bool(h.get("advanced"), hw, "advanced")


def _check_field_mix(mix: Any, what: str, shape: Optional[RunShape]) -> None:
    w = f"{what}: field_mix"
    want = shape.field_mix if shape is not None else None
    if mix is None:
        if want is not None:
            raise RecordError(f"{w} is null, but this run draws its fields from the mix {want[0]!r}")
        return
    expect_dict(mix, w)
    if shape is not None and want is None:
        raise RecordError(f"{w} is set, but this run has no field mix")
    keys = ("name", "stage", "episodes", "threshold", "window", "history")
    expect_keys(mix, w, (), required=keys)
    expect_str(mix["name"], w, "name", allowed=[want[0]] if want is not None else None, max_len=200)
    hi = want[1] - 1 if want is not None else None
    expect_int(mix["stage"], w, "stage", 0, hi)
    expect_int(mix["episodes"], w, "episodes", 0, MAX_RECORD_STEPS)
    expect_float(mix["threshold"], w, "threshold", 0.0, 1.0)
    expect_int(mix["window"], w, "window", 1, MAX_RECORD_STEPS)
    for h in expect_list(mix["history"], w, "history", MAX_HISTORY):
        hw = f"{w}: history entry"
        expect_dict(h, hw)
        expect_keys(h, hw, ("episodes", "success_rate", "stage"))
        expect_int(h.get("episodes"), hw, "episodes", 0, MAX_RECORD_STEPS)
        expect_float(h.get("success_rate"), hw, "success_rate", 0.0, 1.0)
        expect_int(h.get("stage"), hw, "stage", 0, hi)


@dataclass
class Checkpoint:
    steps: int
    model: Path
    stats: Optional[Path]
    record: dict = field(default_factory=dict)
    replay_buffer: Optional[Path] = None  #: the replay buffer's file (SAC, TD3; None: none saved)


def candidates(out: Path) -> list[int]:
    """Step counts of the checkpoint zips in ``out/checkpoints``, newest first."""
    d = Path(out) / "checkpoints"
    steps = [int(m.group(1)) for f in d.glob("rl_model_*_steps.zip") if (m := _ZIP.search(f.name))]
    return sorted(steps, reverse=True)


def inspect(
    out: Path, steps: int, normalize: bool, shape: Optional[RunShape] = None
) -> tuple[Optional[Checkpoint], str]:
    """The checkpoint of ``steps`` if its record is valid (:func:`validate_record`, for a run of ``shape``)
    and its files are complete and intact, else (None, what is wrong)."""
    p = paths(out, steps)
    if not p["record"].exists():
        return None, f"{p['record'].name} is missing (the checkpoint was not completely written)"
    try:
        rec = read_json(p["record"], p["record"].name, expect=dict)
    except OSError as e:
        return None, f"{p['record'].name} is unreadable ({e})"
    except RecordError as e:
        return None, str(e)
    try:
        validate_record(rec, steps, normalize, shape, p["record"].name)
    except RecordError as e:
        return None, str(e)
    files = rec["files"]
    need = ["model"] + (["stats"] if normalize else []) + (["replay_buffer"] if "replay_buffer" in files else [])
    for k in need:
        want = files[k]
        f = p[k]
        if not f.exists():
            return None, f"{f.name} is missing"
        if f.stat().st_size != want["size"] or _sha256(f) != want["sha256"]:
            return None, f"{f.name} does not match its record (truncated or changed)"
    return Checkpoint(
        steps,
        p["model"],
        p["stats"] if normalize else None,
        rec,
        p["replay_buffer"] if "replay_buffer" in files else None,
    ), ""


def find_resumable(
    out: Path, normalize: bool, load: Callable[[Checkpoint], Any], shape: Optional[RunShape] = None
) -> tuple[Checkpoint, Any, list[str]]:
    """The newest complete checkpoint and ``load(checkpoint)``'s result; the reasons older ones were skipped.

    A checkpoint whose record is not valid for a run of ``shape`` (:func:`validate_record`) is skipped
    with the reason, as one with a broken file.

    :raises ResumeError: no checkpoint at all, or none that is complete and loads.
    """
    steps = candidates(out)
    if not steps:
        raise ResumeError(
            f"nothing to resume: {Path(out) / 'checkpoints'} holds no checkpoint (start without --resume)"
        )
    skipped = []
    for n in steps:
        ck, why = inspect(out, n, normalize, shape)
        if ck is not None:
            try:
                return ck, load(ck), skipped
            except Exception as e:  # noqa: BLE001 - a broken file of any kind: try the previous checkpoint
                why = f"{ck.model.name} does not load ({type(e).__name__}: {e})"
        skipped.append(f"{n} steps: {why}")
    raise ResumeError(
        "no checkpoint in "
        + str(Path(out) / "checkpoints")
        + " loads completely with its statistics: "
        + "; ".join(skipped)
    )


# ----------------------------------------------------------------------------------- identity
def read_identity(out: Path) -> Optional[dict]:
    """The identity in ``out/run.json``; None when there is no such file.

    :raises RecordError: the file is not a run record (not JSON, too large or deep, another format,
        no identity object).
    :raises OSError: the file cannot be read.
    """
    p = Path(out) / "run.json"
    if not p.exists():
        return None
    data = read_json(p, str(p), expect=dict)
    if data.get("format") != RUN_FORMAT:
        raise RecordError(f"{p}: 'format' must be {RUN_FORMAT!r}, got {data.get('format')!r:.80}")
    expect_keys(data, str(p), ("format", "identity"))
    return expect_dict(data.get("identity"), str(p), "identity")


def _norm(x: Any) -> Any:
    return json.loads(json.dumps(x, sort_keys=True, default=str))


def owns_folder(out: Path, steps_of: Optional[Callable[[Path], list[int]]] = None) -> bool:
    """Whether ``out`` holds a run that wrote something to keep: a checkpoint, or a finished model.

    A start that failed before its first checkpoint leaves only ``run.json`` / ``sessions.json`` (and
    perhaps evaluations): nothing to resume, so the folder is free for the next start.
    """
    out = Path(out)
    return bool((steps_of or candidates)(out)) or (out / "train_meta.json").exists() or (out / "model.zip").exists()


def _remove_run(out: Path) -> None:
    for name in RUN_ARTIFACTS:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def check_identity(
    out: Path,
    identity: dict,
    resume: bool,
    force: bool,
    log: Optional[Callable[[str], Any]] = None,
    steps_of: Optional[Callable[[Path], list[int]]] = None,
) -> None:
    """Refuse an ``out`` that holds another run, or this run without ``resume`` (unless ``force``).

    With ``force`` the previous run's files (:data:`RUN_ARTIFACTS`) are removed first. A folder whose
    run never wrote a checkpoint (:func:`owns_folder`: a start that failed) is not owned by it: a new
    start takes it over (saying so through ``log``) and ``resume`` there is a :class:`ResumeError`
    (nothing to resume).

    ``steps_of``: the backend's checkpoint listing (default :func:`candidates`, SB3's zips).

    :raises ValueError: ``resume`` and ``force`` together (they contradict each other).
    :raises ResumeError: ``resume`` with no checkpoint in ``out``.
    :raises RunMismatchError: ``out`` holds another run, or this one without ``resume``, or a
        ``run.json`` that is not a run record.
    """
    out = Path(out)
    if resume and force:
        raise ValueError(
            "resume and force contradict each other (--resume continues the run in --out, --force "
            "removes it and starts over); give one of them"
        )
    listing = steps_of or candidates
    owned = owns_folder(out, listing)
    if resume and not listing(out):
        raise ResumeError(f"nothing to resume: {out / 'checkpoints'} holds no checkpoint (start without --resume)")
    leftovers = [n for n in RUN_ARTIFACTS if (out / n).exists()]
    if not owned:
        if leftovers:
            if log is not None:
                log(
                    f"taking over {out}: the run there never wrote a checkpoint (a start that failed); "
                    f"removing its {', '.join(leftovers)}"
                )
            _remove_run(out)
        return
    if force:
        _remove_run(out)
        return
    try:
        old = read_identity(out)
    except (RecordError, OSError) as e:
        raise RunMismatchError(
            f"{out} holds a training run whose run.json cannot be used ({e}); use another --out, "
            "or --force to replace it"
        ) from None
    new = _norm(identity)
    if old is None:
        raise RunMismatchError(
            f"{out} holds a training run without run.json (an older version or another tool); "
            "use another --out, or --force to replace it"
        )
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = ", ".join(f"{k}: {old.get(k)!r:.200} there, {new.get(k)!r:.200} now" for k in diff[:4])
        raise RunMismatchError(f"{out} holds a different run ({detail}); use another --out, or --force to replace it")
    if not resume and listing(out):
        raise RunMismatchError(f"{out} already holds this run; --resume to continue it, or --force to start over")


def write_identity(out: Path, identity: dict) -> None:
    atomic_write_json(Path(out) / "run.json", {"format": RUN_FORMAT, "identity": _norm(identity)}, indent=1)


# ----------------------------------------------------------------------------------- sessions
SESSION_KEYS = ("started_utc", "from_steps", "steps", "wall_s", "end")


def read_sessions(out: Path, log: Optional[Callable[[str], Any]] = None) -> list[dict]:
    """The sessions of ``out/sessions.json``; an unreadable file or a malformed entry is left out, said through ``log``.

    (The sessions are the run's wall-time accounting only: a damaged file never stops a resume.)
    """
    p = Path(out) / "sessions.json"
    if not p.exists():
        return []
    say = log or (lambda *_: None)
    try:
        data = read_json(p, "sessions.json", expect=list)
    except (RecordError, OSError) as e:
        say(f"ignoring {p} ({e}): the wall time of the earlier sessions is not counted")
        return []
    out_list = []
    for i, s in enumerate(data[:MAX_HISTORY]):
        w = f"sessions.json entry {i}"
        try:
            expect_dict(s, w)
            expect_keys(s, w, SESSION_KEYS)
            expect_str(s.get("started_utc"), w, "started_utc", max_len=64)
            expect_int(s.get("from_steps"), w, "from_steps", 0, MAX_RECORD_STEPS)
            expect_int(s.get("steps"), w, "steps", 0, MAX_RECORD_STEPS)
            expect_float(s.get("wall_s"), w, "wall_s", 0.0)
            expect_str(s.get("end"), w, "end", max_len=2000)
        except RecordError as e:
            say(f"ignoring {e}: its wall time is not counted")
            continue
        out_list.append(s)
    return out_list


def write_sessions(out: Path, sessions: list[dict]) -> None:
    atomic_write_json(Path(out) / "sessions.json", sessions, indent=1)
