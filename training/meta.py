"""Run and agent metadata (``train_meta.json``, a shipped agent's ``NAME.json``): read and checked as data.

:func:`read_meta` reads bounded JSON (:func:`radar_avoid_gym.jsonio.read_json`) and :func:`validate_meta`
checks every field a loader uses (env id, algorithm, dimension, frame stack, radar bins, shield
parameters, residual law, env kwargs, seed, counts), so that nothing a stranger wrote is executed or
trusted unchecked. :func:`check_name` is the rule for agent and sweep names (plain file name stems).
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Any, Optional

from radar_avoid_gym import ENV_IDS
from radar_avoid_gym.config import MAX_RADAR_BINS
from radar_avoid_gym.jsonio import RecordError, expect_bool, expect_dict, expect_int, expect_keys, expect_str, read_json

from .hyperparams_parser import MAX_FRAME_STACK as HP_MAX_FRAME_STACK
from .residual import ResidualSpec
from .seeds import MAX_NUMPY_SEED
from .settings import ALGOS
from .shield import ShieldParams

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
#: the radar's largest bin count (``radar_bins``) and the largest frame stack a run's metadata may ask for
MAX_BINS, MAX_FRAME_STACK = MAX_RADAR_BINS, HP_MAX_FRAME_STACK
#: the values of a run's ``backend`` (SB3 on the native or the DummyVecEnv path, RLlib)
BACKENDS = ("native", "dummy", "rllib")
MAX_SEED = MAX_NUMPY_SEED  # what numpy and SB3 seed with
MAX_STEPS = 10**15


def check_name(name: str, what: str = "agent name") -> str:
    """``name`` if it is a plain file name stem (letters, digits, ``.``, ``_``, ``-``; no separators, no ``..``).

    :raises ValueError: otherwise (``"../x"``, ``"a/b"``, ``""``, ...).
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name or len(name) > 100:
        raise ValueError(
            f"{what} {name!r} is not allowed: use letters, digits, '.', '_' and '-' (no path separators, "
            "no '..', at most 100 characters)"
        )
    return name


def _shield_fields() -> dict[str, type]:
    """ShieldParams' fields and the type of each (from its defaults: bool, int or float)."""
    sig = inspect.signature(ShieldParams.__init__)
    return {n: type(p.default) for n, p in sig.parameters.items() if n != "self"}


def validate_meta(meta: Any, what: str) -> dict:
    """A copy of run or agent metadata (``train_meta.json``, ``NAME.json``) whose fields the loaders use are checked.

    Checked (absent or null means the default where there is one): ``env_id`` (required; one of
    :data:`radar_avoid_gym.ENV_IDS`, so that no other module is ever imported by ``gymnasium.make``),
    ``algo`` (required; :data:`.settings.ALGOS`, ``ppo`` for RLlib), ``backend`` (:data:`BACKENDS`),
    ``dim`` (2 or 3, the env id's), ``frame_stack`` (0..:data:`MAX_FRAME_STACK`), ``bins``
    (1..:data:`MAX_BINS`), ``shield``/``memory_shield``/``normalize``/``normalize_actions`` (booleans),
    ``shield_params`` (ShieldParams' fields only, each typed and in its range), ``residual``
    (:meth:`.residual.ResidualSpec.from_meta`, its law existing in ``dim``), ``env_kwargs`` (an object;
    the env checks its values when a loader builds it), ``seed`` (0..2**32-1), ``name``,
    ``timesteps``/``target_timesteps`` (0..1e15), ``n_envs`` (1..4096), ``model`` (an object; see
    :func:`.modelio.validate_model_record`). Other keys (notes, evaluations) pass unread.
    The result has ``dim`` and ``frame_stack`` filled in.

    :raises RecordError: one line naming ``what``, the field and the allowed range.
    """
    m = dict(expect_dict(meta, what))
    for k in ("env_id", "algo"):
        if k not in m:
            raise RecordError(f"{what} has no {k!r}")
    env_id = expect_str(m["env_id"], what, "env_id", allowed=ENV_IDS, max_len=100)
    backend = m.get("backend")
    if backend is not None:
        expect_str(backend, what, "backend", allowed=BACKENDS)
    expect_str(m["algo"], what, "algo", allowed=("ppo",) if backend == "rllib" else ALGOS)
    dim = 2 if "2D" in env_id else 3
    if m.get("dim") is not None and expect_int(m["dim"], what, "dim", 2, 3) != dim:
        raise RecordError(f"{what}: 'dim' is {m['dim']}, but env_id {env_id} is {dim}D")
    m["dim"] = dim
    m["frame_stack"] = (
        expect_int(m["frame_stack"], what, "frame_stack", 0, MAX_FRAME_STACK) if m.get("frame_stack") is not None else 0
    )
    if m.get("bins") is not None:
        expect_int(m["bins"], what, "bins", 1, MAX_BINS)
    for k in ("shield", "memory_shield", "normalize", "normalize_actions"):
        if m.get(k) is not None:
            expect_bool(m[k], what, k)
    if m.get("seed") is not None:
        expect_int(m["seed"], what, "seed", 0, MAX_SEED)
    if m.get("name") is not None:
        expect_str(m["name"], what, "name", max_len=100)
    for k in ("timesteps", "target_timesteps"):
        if m.get(k) is not None:
            expect_int(m[k], what, k, 0, MAX_STEPS)
    if m.get("n_envs") is not None:
        expect_int(m["n_envs"], what, "n_envs", 1, 4096)
    ek = m.get("env_kwargs")
    m["env_kwargs"] = dict(expect_dict(ek, what, "env_kwargs")) if ek is not None else {}
    if m["env_kwargs"].get("field_mix") is not None:
        expect_str(m["env_kwargs"]["field_mix"], what, "env_kwargs: 'field_mix'", max_len=100)
    sp = m.get("shield_params")
    if sp is not None:
        fields = _shield_fields()
        expect_keys(expect_dict(sp, what, "shield_params"), f"{what}: 'shield_params'", fields)
        for k, v in sp.items():
            key = f"shield_params: {k!r}"
            if fields[k] is bool:
                expect_bool(v, what, key)
            elif fields[k] is int:
                expect_int(v, what, key, 1, 100_000)
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not -1e9 <= v <= 1e9:
                raise RecordError(f"{what}: {key} must be a finite number, got {v!r:.80}")
        try:
            ShieldParams(**sp)
        except ValueError as e:
            raise RecordError(f"{what}: 'shield_params': {e}") from None
    if m.get("residual"):
        try:
            ResidualSpec.from_meta(m["residual"]).check_dim(dim)
        except ValueError as e:
            raise RecordError(f"{what}: 'residual': {e}") from None
    if m.get("model") is not None:
        expect_dict(m["model"], what, "model")
    return m


def read_meta(path: Path, what: Optional[str] = None) -> dict:
    """Run or agent metadata from ``path``: bounded JSON (:func:`~radar_avoid_gym.jsonio.read_json`), then :func:`validate_meta`."""
    what = what or str(path)
    return validate_meta(read_json(path, what, expect=dict), what)
