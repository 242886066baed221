"""Saving and loading SB3 models without unpickling anything: a JSON model record plus ``weights_only`` weights.

An SB3 zip holds ``data``, a JSON document whose ``:serialized:`` values are cloudpickled Python
objects (the policy class, the spaces, the schedules, the last observation, ...), and the state
dicts as ``.pth`` entries. SB3's ``Model.load`` unpickles ``data``: a value added to it by someone
else runs code on load. This module never reads a ``:serialized:`` value. Instead, whenever the
project saves a model it also writes a *model record* (:func:`model_record`), plain JSON::

    {"format": "radar-avoid-gym/model/1", "algo": "ppo", "policy": "MlpPolicy",
     "observation_space": {"type": "Box", "shape": [8], "dtype": "float32", "low": [...], "high": [...]},
     "action_space": {"type": "Box", "shape": [2], "dtype": "float32", "low": [-1, -1], "high": [1, 1]},
     "policy_kwargs": {"net_arch": [64, 64], "activation_fn": "Tanh", "log_std_init": -0.5, "ortho_init": true, ...},
     "counters": {"num_timesteps": 2502656, "n_updates": 3055, "episode_num": 0}}

Where a model's record lives:

* a run's ``model.zip`` and ``best_model.zip``: the sidecar files ``model.json`` and
  ``best_model.json`` beside them (:func:`write_sidecar`, :func:`read_sidecar`);
* a checkpoint ``checkpoints/rl_model_<N>_steps.zip``: the ``"model"`` entry of its record
  ``rl_model_<N>_steps.json`` (:mod:`.checkpoints`);
* a shipped agent ``NAME.zip``: the ``"model"`` entry of its metadata ``NAME.json`` (:mod:`.agents`).

Every field of a record is checked (:func:`validate_model_record`): the algorithm and the policy
alias from short whitelists, Box spaces with bounded shapes and finite bounds, the architecture
(``net_arch`` widths and depth, the activation and the optimiser by name from
:data:`~.hyperparams_parser.ACTIVATIONS` / :data:`~.hyperparams_parser.OPTIMIZERS`, ``log_std_init``,
``ortho_init``, ..., the LSTM sizes of ``recurrent-ppo``) and an upper bound on the parameter count,
so that a record cannot make the loader allocate gigabytes. Errors are one-line
:class:`~radar_avoid_gym.jsonio.RecordError` (a ``ValueError``) naming the file and the field.

Loading:

* :func:`load_model_safely` rebuilds the policy from its record and loads ``policy.pth`` with
  torch's ``weights_only=True``; it returns the SB3 *policy* (its ``predict`` is the model's), for
  prediction: no algorithm, no replay buffer;
* :func:`load_state_into` loads a checkpoint into a freshly built model (``train --resume``): every
  state dict SB3 stores (policy, optimisers) and its torch variables (SAC's ``log_ent_coef``), and
  the step counters from the record (or, for a checkpoint without one, the plain JSON integers
  of ``data``);
* :func:`load_model_trusted` is SB3's own ``load`` (it unpickles), with a warning, for a zip without
  a record when the caller says it trusts the file (``trust_pickle=True`` / ``--trust-pickle``);
* :func:`load_model` picks one of the two for a prediction-only load.
"""

from __future__ import annotations

import inspect
import io
import math
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from radar_avoid_gym.atomic import atomic_write_json
from radar_avoid_gym.jsonio import (
    RecordError,
    expect_bool,
    expect_dict,
    expect_float,
    expect_int,
    expect_keys,
    expect_list,
    expect_str,
    parse_json,
    read_json,
)

from .hyperparams_parser import ACTIVATIONS, OPTIMIZERS
from .settings import algo_class

__all__ = [
    "MODEL_FORMAT",
    "ALGO_POLICIES",
    "ModelSpec",
    "model_record",
    "validate_model_record",
    "box_record",
    "box_from_record",
    "load_model_safely",
    "load_state_into",
    "load_model_trusted",
    "load_model",
    "sidecar_path",
    "write_sidecar",
    "read_sidecar",
    "read_zip_entries",
    "torch_load_weights",
    "load_state_dict_checked",
]

MODEL_FORMAT = "radar-avoid-gym/model/1"
#: the policy aliases the safe loader rebuilds, per algorithm (the MLP policies; observations are flat boxes)
ALGO_POLICIES = {
    "ppo": ("MlpPolicy",),
    "sac": ("MlpPolicy",),
    "td3": ("MlpPolicy",),
    "recurrent-ppo": ("MlpLstmPolicy",),
}
#: entries of a model zip, and bytes of one entry, read at most
MAX_ZIP_ENTRIES = 64
MAX_ENTRY_BYTES = 256 * 1024 * 1024
#: bounds of an architecture in a record
MAX_WIDTH = 4096
MAX_LAYERS = 16
MAX_LSTM_LAYERS = 8
MAX_CRITICS = 10
#: the most parameters a record may describe (about 80 MB of float32; the shipped agents have ~20,000)
MAX_PARAMS = 20_000_000
#: the most elements of an observation or action box
MAX_SPACE_SIZE = 65_536
MAX_SPACE_DIMS = 3
#: largest magnitude of a finite space bound
MAX_BOUND = 1e30
MAX_COUNTER = 10**15
_DTYPES = ("float32", "float64")
_ON_POLICY = ("use_sde", "log_std_init", "full_std", "use_expln", "squash_output", "ortho_init")
_COMMON = (
    "net_arch",
    "activation_fn",
    "normalize_images",
    "optimizer_class",
    "optimizer_kwargs",
    "share_features_extractor",
)
#: the policy_kwargs a record holds for each algorithm (all of them required)
POLICY_KWARGS = {
    "ppo": _COMMON + _ON_POLICY,
    "recurrent-ppo": _COMMON + _ON_POLICY + ("lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm"),
    "sac": _COMMON + ("use_sde", "log_std_init", "use_expln", "clip_mean", "n_critics"),
    "td3": _COMMON + ("n_critics",),
}
_ARCH_KEYS = {"ppo": ("pi", "vf"), "recurrent-ppo": ("pi", "vf"), "sac": ("pi", "qf"), "td3": ("pi", "qf")}
_COUNTERS = ("num_timesteps", "n_updates", "episode_num")
_TRUST_HINT = (
    "loading it would unpickle its data, which can run code: pass --trust-pickle (trust_pickle=True) "
    "only for a file you trust"
)


def algo_name(model: Any) -> str:
    """The project's name of an SB3 model's algorithm (:data:`ALGO_POLICIES`' keys).

    :raises ValueError: another algorithm.
    """
    from stable_baselines3 import PPO, SAC, TD3

    try:
        from sb3_contrib import RecurrentPPO
    except ImportError:  # pragma: no cover - sb3-contrib is part of the train extra
        RecurrentPPO = None
    if RecurrentPPO is not None and isinstance(model, RecurrentPPO):
        return "recurrent-ppo"
    for cls, name in ((PPO, "ppo"), (SAC, "sac"), (TD3, "td3")):
        if isinstance(model, cls):
            return name
    raise ValueError(
        f"model_record: {type(model).__name__} is not one of the project's algorithms ({', '.join(ALGO_POLICIES)})"
    )


def _algo_class(algo: str) -> Any:
    return algo_class(algo)


# ----------------------------------------------------------------------------------- spaces
def box_record(space: Any, what: str = "space") -> dict:
    """A gymnasium ``Box`` as a JSON record (shape, dtype, flat ``low``/``high`` lists).

    :raises ValueError: not a Box of float32/float64.
    """
    from gymnasium import spaces

    if not isinstance(space, spaces.Box) or str(space.dtype) not in _DTYPES:
        raise ValueError(f"model_record: {what} must be a float32/float64 Box, got {space!r}")
    return {
        "type": "Box",
        "shape": [int(n) for n in space.shape],
        "dtype": str(space.dtype),
        "low": [float(x) for x in np.asarray(space.low, dtype=np.float64).ravel()],
        "high": [float(x) for x in np.asarray(space.high, dtype=np.float64).ravel()],
    }


def _float(
    value: Any, what: str, key: Any = None, lo: Optional[float] = None, hi: Optional[float] = None, finite: bool = True
) -> float:
    """:func:`~radar_avoid_gym.jsonio.expect_float`, also for integers too large for a float (a RecordError, not an OverflowError)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
        raise RecordError(f"{what}: {key!r} must be a number of magnitude at most 1e300, got {value!r:.40}")
    return expect_float(value, what, key, lo, hi, finite=finite)


def _bound(value: Any, what: str, key: str, i: int) -> float:
    x = _float(value, what, f"{key}[{i}]", finite=False)
    if not math.isinf(x) and abs(x) > MAX_BOUND:
        raise RecordError(
            f"{what}: {key}[{i}] must be a number in [-{MAX_BOUND:g}, {MAX_BOUND:g}] or +-Infinity, got {value!r}"
        )
    return x


def box_from_record(rec: Any, what: str) -> Any:
    """The ``Box`` of a :func:`box_record` (validated: shape, dtype, bounds with ``low <= high``).

    :raises RecordError: a field out of range (named).
    """
    from gymnasium import spaces

    expect_dict(rec, what)
    expect_keys(rec, what, ("type", "shape", "dtype", "low", "high"))
    for k in ("type", "shape", "dtype", "low", "high"):
        if k not in rec:
            raise RecordError(f"{what} has no {k!r}")
    expect_str(rec["type"], what, "type", allowed=("Box",))
    shape = expect_list(rec["shape"], what, "shape", max_len=MAX_SPACE_DIMS)
    if not shape:
        raise RecordError(f"{what}: 'shape' must list 1 to {MAX_SPACE_DIMS} sizes, got []")
    dims = [expect_int(n, what, "shape", 1, MAX_SPACE_SIZE) for n in shape]
    size = int(np.prod(dims))
    if size > MAX_SPACE_SIZE:
        raise RecordError(f"{what}: 'shape' {dims} has {size} elements; at most {MAX_SPACE_SIZE} are allowed")
    dtype = expect_str(rec["dtype"], what, "dtype", allowed=_DTYPES)
    bounds = {}
    for k in ("low", "high"):
        vals = expect_list(rec[k], what, k, max_len=MAX_SPACE_SIZE)
        if len(vals) != size:
            raise RecordError(f"{what}: {k!r} must list {size} numbers (the shape {dims}), got {len(vals)}")
        bounds[k] = np.array([_bound(v, what, k, i) for i, v in enumerate(vals)], dtype=np.float64)
    bad = np.flatnonzero(bounds["low"] > bounds["high"])
    if bad.size:
        i = int(bad[0])
        raise RecordError(f"{what}: 'low'[{i}] = {bounds['low'][i]!r} is above 'high'[{i}] = {bounds['high'][i]!r}")
    return spaces.Box(
        low=bounds["low"].reshape(dims).astype(dtype),
        high=bounds["high"].reshape(dims).astype(dtype),
        dtype=np.dtype(dtype),
    )


# ----------------------------------------------------------------------------------- record
def _net_arch_record(arch: Any, algo: str) -> Any:
    if isinstance(arch, (list, tuple)):
        return [int(n) for n in arch]
    if isinstance(arch, dict):
        return {str(k): [int(n) for n in v] for k, v in arch.items()}
    raise ValueError(f"model_record: net_arch must be a list or a dict of lists, got {arch!r}")


def _by_name(obj: Any, module: Any, names: tuple, what: str) -> str:
    name = getattr(obj, "__name__", None)
    if name not in names or getattr(module, name, None) is not obj:
        raise ValueError(f"model_record: {what} {obj!r} is not one of {', '.join(names)}")
    return name


def _optimizer_kwargs_record(kw: Any) -> dict:
    out = {}
    for k, v in dict(kw or {}).items():
        out[str(k)] = [float(x) for x in v] if isinstance(v, (list, tuple)) else v
    return out


def model_record(model: Any) -> dict:
    """The JSON record of an SB3 model (see the module doc): what :func:`load_model_safely` rebuilds it from.

    :raises ValueError: a model the safe loader could not rebuild (another algorithm or policy,
        a custom features extractor, LSTM kwargs, spaces other than float boxes).
    """
    import torch

    from stable_baselines3.common.torch_layers import FlattenExtractor

    algo = algo_name(model)
    pol = model.policy
    aliases = [a for a, c in type(model).policy_aliases.items() if c is type(pol) and a in ALGO_POLICIES[algo]]
    if not aliases:
        raise ValueError(f"model_record: policy {type(pol).__name__} is not one of {', '.join(ALGO_POLICIES[algo])}")
    ctor = pol._get_constructor_parameters()
    if ctor.get("features_extractor_class") is not FlattenExtractor or ctor.get("features_extractor_kwargs"):
        raise ValueError("model_record: only the default FlattenExtractor (no features_extractor_kwargs) is recorded")
    kw: dict[str, Any] = {
        "net_arch": _net_arch_record(ctor["net_arch"], algo),
        "activation_fn": _by_name(ctor["activation_fn"], torch.nn, ACTIVATIONS, "activation_fn"),
        "normalize_images": bool(ctor.get("normalize_images", True)),
        "optimizer_class": _by_name(ctor["optimizer_class"], torch.optim, OPTIMIZERS, "optimizer_class"),
        "optimizer_kwargs": _optimizer_kwargs_record(ctor.get("optimizer_kwargs")),
        "share_features_extractor": bool(getattr(pol, "share_features_extractor", True)),
    }
    if algo in ("ppo", "recurrent-ppo"):
        dist = pol.dist_kwargs or {}
        kw.update(
            use_sde=bool(ctor["use_sde"]),
            log_std_init=float(ctor["log_std_init"]),
            full_std=bool(dist.get("full_std", True)),
            use_expln=bool(dist.get("use_expln", False)),
            squash_output=bool(dist.get("squash_output", False)),
            ortho_init=bool(ctor["ortho_init"]),
        )
    if algo == "recurrent-ppo":
        if pol.lstm_kwargs:
            raise ValueError(f"model_record: lstm_kwargs are not recorded, got {pol.lstm_kwargs!r}")
        kw.update(
            lstm_hidden_size=int(pol.lstm_output_dim),
            n_lstm_layers=int(pol.lstm_actor.num_layers),
            shared_lstm=bool(pol.shared_lstm),
            enable_critic_lstm=bool(pol.enable_critic_lstm),
        )
    if algo == "sac":
        kw.update(
            use_sde=bool(ctor["use_sde"]),
            log_std_init=float(ctor["log_std_init"]),
            use_expln=bool(ctor["use_expln"]),
            clip_mean=float(ctor["clip_mean"]),
        )
    if algo in ("sac", "td3"):
        kw["n_critics"] = int(ctor["n_critics"])
    rec = {
        "format": MODEL_FORMAT,
        "algo": algo,
        "policy": aliases[0],
        "observation_space": box_record(model.observation_space, "observation_space"),
        "action_space": box_record(model.action_space, "action_space"),
        "policy_kwargs": kw,
        "counters": {
            "num_timesteps": int(model.num_timesteps),
            "n_updates": int(getattr(model, "_n_updates", 0)),
            "episode_num": int(getattr(model, "_episode_num", 0)),
        },
    }
    try:
        validate_model_record(rec, "model record")
    except RecordError as e:
        raise ValueError(f"model_record: the model cannot be recorded ({e})") from None
    return rec


@dataclass(frozen=True)
class ModelSpec:
    """A validated model record: what to build and the counters to restore."""

    algo: str
    policy: str  #: the SB3 alias (``MlpPolicy``, ``MlpLstmPolicy``)
    policy_class: Any
    observation_space: Any
    action_space: Any
    policy_kwargs: dict  #: ready for the policy constructor (classes resolved)
    counters: dict
    record: dict  #: the record as given (JSON)

    def architecture(self) -> dict:
        """The record without its counters (what two records of one run must share)."""
        return {k: v for k, v in self.record.items() if k != "counters"}

    def build(self, what: str) -> Any:
        """A new policy of this architecture (CPU, evaluation mode), its weights untrained.

        :raises RecordError: the policy constructor refuses the combination of kwargs.
        """
        try:
            pol = self.policy_class(self.observation_space, self.action_space, lambda _: 0.0, **self.policy_kwargs)
        except (ValueError, TypeError, RuntimeError, AssertionError, KeyError, IndexError) as e:
            raise RecordError(
                f"{what}: the policy cannot be built from the record's policy_kwargs ({type(e).__name__}: {_line(e)})"
            ) from None
        pol.set_training_mode(False)
        return pol


def _line(e: BaseException, n: int = 300) -> str:
    s = " ".join(str(e).split())
    return s if len(s) <= n else s[: n - 3] + "..."


def _arch_lists(value: Any, what: str, algo: str) -> tuple[Any, list[list[int]]]:
    key = "policy_kwargs: 'net_arch'"
    if isinstance(value, list):
        if len(value) > MAX_LAYERS:
            raise RecordError(f"{what}: {key} holds {len(value)} layers; at most {MAX_LAYERS} are allowed")
        widths = [expect_int(n, what, key, 1, MAX_WIDTH) for n in value]
        return widths, [widths]
    if isinstance(value, dict):
        expect_keys(value, f"{what}: {key}", _ARCH_KEYS[algo])
        out = {}
        for k, v in value.items():
            expect_list(v, what, f"{key}[{k!r}]", max_len=MAX_LAYERS)
            out[k] = [expect_int(n, what, f"{key}[{k!r}]", 1, MAX_WIDTH) for n in v]
        return out, list(out.values())
    raise RecordError(
        f"{what}: {key} must be a list of layer widths or an object of such lists "
        f"({', '.join(_ARCH_KEYS[algo])}), got {value!r:.80}"
    )


def _optimizer_kwargs(value: Any, cls: Any, what: str) -> dict:
    key = "policy_kwargs: 'optimizer_kwargs'"
    expect_dict(value, what, key)
    try:
        params = inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):  # pragma: no cover - torch's optimisers have signatures
        params = {}
    allowed = [
        n
        for n, p in params.items()
        if n not in ("self", "params", "lr") and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    expect_keys(value, f"{what}: {key}", allowed)
    out: dict[str, Any] = {}
    for k, v in value.items():
        name = f"{key}[{k!r}]"
        if v is None or isinstance(v, bool):
            out[k] = v
        elif isinstance(v, list):
            expect_list(v, what, name, max_len=4)
            out[k] = tuple(_float(x, what, name, -1e6, 1e6) for x in v)
        else:
            out[k] = _float(v, what, name, -1e6, 1e6)
    return out


def _param_estimate(obs: int, act: int, algo: str, arch: list[list[int]], kw: dict) -> int:
    """An upper bound of the parameter count of the architecture (to refuse absurd records before building)."""

    def mlp(inp: int, widths: list[int]) -> tuple[int, int]:
        n = 0
        for w in widths:
            n += (inp + 1) * w
            inp = w
        return n, inp

    feat = obs
    total = 0
    if algo == "recurrent-ppo":
        h, layers = kw["lstm_hidden_size"], kw["n_lstm_layers"]
        lstm = 4 * h * (obs + h + 2) + (layers - 1) * 4 * h * (2 * h + 2)
        total += 2 * lstm + (obs + 1) * h
        feat = h
    copies = 1 + 2 * kw.get("n_critics", 1) if algo in ("sac", "td3") else 2
    for widths in arch:
        n, out = mlp(feat + act, widths)
        total += copies * (n + (out + 1) * max(act, 1) * 2)
    return total


def validate_model_record(rec: Any, what: str, algo: Optional[str] = None) -> ModelSpec:
    """The :class:`ModelSpec` of a model record, every field checked (see the module doc).

    :param what: names the record in errors (a file, or a file and its key).
    :param algo: the algorithm the record must be of (the run's or agent's metadata), if known.
    :raises RecordError: a field missing, of the wrong type or out of range (named), unknown keys.
    """
    import torch

    expect_dict(rec, what)
    keys = ("format", "algo", "policy", "observation_space", "action_space", "policy_kwargs", "counters")
    expect_keys(rec, what, (), required=keys, note=f" (a model record needs {', '.join(keys)})")
    expect_str(rec["format"], what, "format", allowed=(MODEL_FORMAT,))
    a = expect_str(rec["algo"], what, "algo", allowed=tuple(ALGO_POLICIES))
    if algo is not None and a != algo:
        raise RecordError(f"{what}: 'algo' is {a!r}, but the metadata says {algo!r}")
    alias = expect_str(rec["policy"], what, "policy", allowed=ALGO_POLICIES[a])
    obs = box_from_record(rec["observation_space"], f"{what}: 'observation_space'")
    act = box_from_record(rec["action_space"], f"{what}: 'action_space'")
    if len(obs.shape) != 1 or len(act.shape) != 1:
        raise RecordError(
            f"{what}: the MLP policies take flat spaces; got observation shape {list(obs.shape)} and "
            f"action shape {list(act.shape)}"
        )
    if not (np.all(np.isfinite(act.low)) and np.all(np.isfinite(act.high))):
        raise RecordError(f"{what}: 'action_space' bounds must be finite")
    kwr = expect_dict(rec["policy_kwargs"], what, "policy_kwargs")
    need = POLICY_KWARGS[a]
    expect_keys(kwr, f"{what}: 'policy_kwargs'", (), required=need)
    pk = "policy_kwargs"
    kw: dict[str, Any] = {}
    kw["net_arch"], lists = _arch_lists(kwr["net_arch"], what, a)
    kw["activation_fn"] = getattr(
        torch.nn, expect_str(kwr["activation_fn"], what, f"{pk}: 'activation_fn'", allowed=ACTIVATIONS)
    )
    opt = getattr(torch.optim, expect_str(kwr["optimizer_class"], what, f"{pk}: 'optimizer_class'", allowed=OPTIMIZERS))
    kw["optimizer_class"] = opt
    kw["optimizer_kwargs"] = _optimizer_kwargs(kwr["optimizer_kwargs"], opt, what)
    for k in (
        "normalize_images",
        "share_features_extractor",
        "use_sde",
        "full_std",
        "use_expln",
        "squash_output",
        "ortho_init",
        "shared_lstm",
        "enable_critic_lstm",
    ):
        if k in need:
            kw[k] = expect_bool(kwr[k], what, f"{pk}: {k!r}")
    if "log_std_init" in need:
        kw["log_std_init"] = _float(kwr["log_std_init"], what, f"{pk}: 'log_std_init'", -20.0, 20.0)
    if "clip_mean" in need:
        kw["clip_mean"] = _float(kwr["clip_mean"], what, f"{pk}: 'clip_mean'", 0.0, 100.0)
    if "n_critics" in need:
        kw["n_critics"] = expect_int(kwr["n_critics"], what, f"{pk}: 'n_critics'", 1, MAX_CRITICS)
    if "lstm_hidden_size" in need:
        kw["lstm_hidden_size"] = expect_int(kwr["lstm_hidden_size"], what, f"{pk}: 'lstm_hidden_size'", 1, MAX_WIDTH)
        kw["n_lstm_layers"] = expect_int(kwr["n_lstm_layers"], what, f"{pk}: 'n_lstm_layers'", 1, MAX_LSTM_LAYERS)
        if kw["shared_lstm"] and kw["enable_critic_lstm"]:
            raise RecordError(f"{what}: 'policy_kwargs': shared_lstm and enable_critic_lstm cannot both be true")
        if kw["shared_lstm"] and not kw["share_features_extractor"]:
            raise RecordError(f"{what}: 'policy_kwargs': shared_lstm needs share_features_extractor")
    if kw.get("squash_output") and not kw.get("use_sde"):
        raise RecordError(f"{what}: 'policy_kwargs': squash_output is only allowed with use_sde")
    n = _param_estimate(int(obs.shape[0]), int(act.shape[0]), a, lists, kw)
    if n > MAX_PARAMS:
        raise RecordError(
            f"{what}: 'policy_kwargs' describe about {n:,} parameters; at most {MAX_PARAMS:,} are allowed"
        )
    cr = expect_dict(rec["counters"], what, "counters")
    expect_keys(cr, f"{what}: 'counters'", (), required=_COUNTERS)
    counters = {k: expect_int(cr[k], what, f"counters: {k!r}", 0, MAX_COUNTER) for k in _COUNTERS}
    cls = _algo_class(a).policy_aliases[alias]
    return ModelSpec(a, alias, cls, obs, act, kw, counters, rec)


# ----------------------------------------------------------------------------------- zip entries
def read_zip_entries(zip_path: Union[str, Path], names: list[str], what: str, optional: tuple = ()) -> dict[str, bytes]:
    """The bytes of the entries ``names`` of a zip (each at most :data:`MAX_ENTRY_BYTES`); nothing is unpickled.

    Names in ``optional`` may be absent (left out of the result).

    :raises RecordError: not a zip, too many entries, an entry missing, too large or unreadable.
    :raises OSError: the file cannot be opened.
    """
    try:
        zf = zipfile.ZipFile(zip_path)
    except zipfile.BadZipFile as e:
        raise RecordError(f"{what} is not a zip file ({e})") from None
    out = {}
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ZIP_ENTRIES:
            raise RecordError(f"{what} holds {len(infos)} entries; at most {MAX_ZIP_ENTRIES} are read")
        have = {i.filename: i for i in infos}
        for name in names:
            info = have.get(name)
            if info is None:
                if name in optional:
                    continue
                raise RecordError(f"{what} has no {name} entry")
            if info.file_size > MAX_ENTRY_BYTES:
                raise RecordError(f"{what}: {name} is {info.file_size:,} bytes; at most {MAX_ENTRY_BYTES:,} are read")
            try:
                with zf.open(info) as f:
                    data = f.read(MAX_ENTRY_BYTES + 1)
            except (zipfile.BadZipFile, RuntimeError, NotImplementedError, EOFError, ValueError, OSError) as e:
                raise RecordError(f"{what}: {name} is unreadable ({type(e).__name__}: {_line(e)})") from None
            if len(data) > MAX_ENTRY_BYTES:
                raise RecordError(f"{what}: {name} is larger than {MAX_ENTRY_BYTES:,} bytes")
            out[name] = data
    return out


def torch_load_weights(data: bytes, what: str) -> Any:
    """``torch.load`` of bytes with ``weights_only=True`` (tensors and plain containers only), on the CPU.

    :raises RecordError: the bytes are not such a file (or name anything else to unpickle).
    """
    import torch

    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any failure of the restricted unpickler is a bad file
        raise RecordError(f"{what} does not load as weights ({type(e).__name__}: {_line(e, 200)})") from None


def _tensor_dict(obj: Any, what: str) -> dict:
    import torch

    if not isinstance(obj, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in obj.items()):
        raise RecordError(f"{what} must hold a state dict (names -> tensors), got {type(obj).__name__}")
    for k, v in obj.items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise RecordError(f"{what}: {k} holds non-finite values")
    return obj


def load_state_dict_checked(module: Any, sd: Any, what: str) -> None:
    """``module.load_state_dict(sd, strict=True)`` for a state dict read with :func:`torch_load_weights`.

    :raises RecordError: not a dict of tensors, non-finite values, or other names or shapes than the module's.
    """
    sd = _tensor_dict(sd, what)
    try:
        module.load_state_dict(sd, strict=True)
    except (RuntimeError, KeyError, ValueError, TypeError) as e:
        raise RecordError(f"{what} does not match the recorded architecture ({_line(e, 240)})") from None


def _plain(v: Any) -> bool:
    if v is None or isinstance(v, (bool, str)):
        return True
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    if isinstance(v, (list, tuple)):
        return len(v) <= 8 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
    return False


def _load_optimizer_state(opt: Any, sd: Any, what: str) -> None:
    import torch

    if not isinstance(sd, dict) or set(sd) != {"state", "param_groups"} or not isinstance(sd["param_groups"], list):
        raise RecordError(f"{what} must hold an optimizer state dict ('state', 'param_groups')")
    for g in sd["param_groups"]:
        if not isinstance(g, dict) or not all(_plain(v) for k, v in g.items() if k != "params"):
            raise RecordError(f"{what}: a parameter group holds a value other than finite numbers and flags")
    try:
        opt.load_state_dict(sd)
    except (RuntimeError, KeyError, ValueError, TypeError, IndexError) as e:
        raise RecordError(f"{what} does not match the model's optimizer ({_line(e, 240)})") from None
    for group in opt.param_groups:
        for p in group["params"]:
            for name, t in opt.state.get(p, {}).items():
                if isinstance(t, torch.Tensor) and t.dim() > 0 and t.shape != p.shape:
                    raise RecordError(
                        f"{what}: optimizer state {name!r} has shape {list(t.shape)}, its parameter {list(p.shape)}"
                    )
                if isinstance(t, torch.Tensor) and t.is_floating_point() and not bool(torch.isfinite(t).all()):
                    raise RecordError(f"{what}: optimizer state {name!r} holds non-finite values")


# ----------------------------------------------------------------------------------- loading
def load_model_safely(
    zip_path: Union[str, Path], record: Any, what: Optional[str] = None, algo: Optional[str] = None
) -> Any:
    """The policy of an SB3 zip, rebuilt from its model record, weights read with ``weights_only`` (no unpickling).

    Returns the SB3 policy (``predict(observation, state, episode_start, deterministic)``, the same
    as the model's) in evaluation mode on the CPU: prediction only (no algorithm, no replay buffer).

    :param record: the model record (see :func:`model_record`), e.g. from :func:`read_sidecar`.
    :param what: names the record in errors (its file, e.g. ``model.json`` or ``NAME.json: 'model'``;
        default: the zip's path).
    :param algo: the algorithm the record must be of, if known.
    :raises RecordError: the record is invalid, or ``policy.pth`` is missing, unreadable or of another architecture.
    """
    zp = Path(zip_path)
    what = what or f"{zp} (model record)"
    spec = validate_model_record(record, what, algo)
    raw = read_zip_entries(zp, ["policy.pth"], str(zp))
    sd = torch_load_weights(raw["policy.pth"], f"{zp}: policy.pth")
    policy = spec.build(what)
    load_state_dict_checked(policy, sd, f"{zp}: policy.pth")
    policy.set_training_mode(False)
    if spec.policy_kwargs.get("use_sde"):
        policy.reset_noise()
    return policy


def _counters_from_data(raw: bytes, what: str) -> dict:
    """num_timesteps, _n_updates, _episode_num from the plain JSON of SB3's ``data`` (no ``:serialized:`` value is read)."""
    data = expect_dict(parse_json(raw, what), what)
    out = {}
    for key, name in (("num_timesteps", "num_timesteps"), ("_n_updates", "n_updates"), ("_episode_num", "episode_num")):
        v = data.get(key, 0)
        out[name] = expect_int(v, what, key, 0, MAX_COUNTER)
    return out


def load_state_into(
    model: Any, zip_path: Union[str, Path], record: Any = None, what: Optional[str] = None, steps: Optional[int] = None
) -> Any:
    """Load a saved model's state into ``model``, a fresh model of the same run (``train --resume``); no unpickling.

    Loads every state dict SB3 saves (``model._get_torch_save_params()``: the policy and the
    optimisers) and the torch variables (SAC's ``log_ent_coef``) with ``weights_only``, and sets
    ``num_timesteps``, ``_n_updates`` and ``_episode_num`` from ``record`` (the checkpoint's model
    record) or, without one, from the plain JSON integers of the zip's ``data``; every
    ``:serialized:`` entry of ``data`` is ignored.

    :param record: the model record, or None (an older checkpoint).
    :param steps: the step count the counters must show (the checkpoint's), if known.
    :raises RecordError: the record describes another model, or an entry is missing, unreadable or does not fit.
    """
    import torch
    from stable_baselines3.common.save_util import recursive_getattr

    zp = Path(zip_path)
    what = what or str(zp)
    if record is not None:
        spec = validate_model_record(record, f"{what} (model record)")
        mine = {k: v for k, v in model_record(model).items() if k != "counters"}
        theirs = spec.architecture()
        if mine != theirs:
            diff = [k for k in sorted(set(mine) | set(theirs)) if mine.get(k) != theirs.get(k)]
            raise RecordError(f"{what}: its model record describes another model ({', '.join(diff)} differ)")
        counters = spec.counters
    state_names, var_names = model._get_torch_save_params()
    entries = [f"{n}.pth" for n in state_names] + (["pytorch_variables.pth"] if var_names else [])
    raw = read_zip_entries(zp, entries + ([] if record is not None else ["data"]), str(zp))
    if record is None:
        counters = _counters_from_data(raw["data"], f"{zp}: data")
    if steps is not None and counters["num_timesteps"] != steps:
        raise RecordError(f"{what}: counters say {counters['num_timesteps']} steps, the checkpoint {steps}")
    for name in state_names:
        sd = torch_load_weights(raw[f"{name}.pth"], f"{zp}: {name}.pth")
        target = recursive_getattr(model, name)
        if isinstance(target, torch.optim.Optimizer):
            _load_optimizer_state(target, sd, f"{zp}: {name}.pth")
        else:
            load_state_dict_checked(target, sd, f"{zp}: {name}.pth")
    if var_names:
        tv = torch_load_weights(raw["pytorch_variables.pth"], f"{zp}: pytorch_variables.pth")
        tv = _tensor_dict(tv, f"{zp}: pytorch_variables.pth")
        for name in var_names:
            cur = recursive_getattr(model, name)
            new = tv.get(name)
            if new is None or tuple(new.shape) != tuple(cur.shape):
                raise RecordError(f"{zp}: pytorch_variables.pth has no {name} of shape {list(cur.shape)}")
            with torch.no_grad():
                cur.data.copy_(new.data)
    model.num_timesteps = counters["num_timesteps"]
    model._n_updates = counters["n_updates"]
    model._episode_num = counters["episode_num"]
    if getattr(model, "use_sde", False):
        model.policy.reset_noise()
    return model


def load_model_trusted(
    zip_path: Union[str, Path], algo: str, env: Any = None, what: Optional[str] = None, **kwargs: Any
) -> Any:
    """SB3's own ``load`` of a zip the caller trusts: it unpickles the zip's ``data`` (which can run code); warns.

    Off-policy models get a one-transition replay buffer unless ``buffer_size`` is given (the
    loaded model is for prediction; its saved buffer size, often 1e6, is not allocated).
    """
    what = what or str(zip_path)
    warnings.warn(
        f"{what}: loading with Stable-Baselines3's own load, which unpickles the zip's data and can run "
        "code, because the caller trusts it (trust_pickle / --trust-pickle)",
        UserWarning,
        stacklevel=2,
    )
    if algo in ("sac", "td3"):
        kwargs.setdefault("buffer_size", 1)
    kwargs.setdefault("device", "cpu")
    return _algo_class(algo).load(str(zip_path), env=env, **kwargs)


def load_model(
    zip_path: Union[str, Path], record: Any, algo: str, *, trust_pickle: bool = False, what: Optional[str] = None
) -> Any:
    """A model for prediction (``predict``): safely from its record, or, without one, SB3's load if trusted.

    :param what: names the record in errors (see :func:`load_model_safely`).
    :raises RecordError: no record and not ``trust_pickle`` (a one-line error naming the trust flag),
        or an invalid record or weights.
    """
    if record is not None:
        return load_model_safely(zip_path, record, what, algo=algo)
    if not trust_pickle:
        raise RecordError(f"{zip_path} has no model record (an older run, or a zip from elsewhere); {_TRUST_HINT}")
    return load_model_trusted(zip_path, algo)


# ----------------------------------------------------------------------------------- sidecars
def sidecar_path(zip_path: Union[str, Path]) -> Path:
    """The model record beside a run's model zip: ``model.zip`` -> ``model.json``."""
    return Path(zip_path).with_suffix(".json")


def write_sidecar(zip_path: Union[str, Path], model: Any) -> Path:
    """Write ``model``'s record beside ``zip_path`` (atomically; after the zip, so a record never precedes its model)."""
    return atomic_write_json(sidecar_path(zip_path), model_record(model), indent=1)


def read_sidecar(zip_path: Union[str, Path]) -> Optional[dict]:
    """The model record beside ``zip_path`` (bounded JSON, :func:`~radar_avoid_gym.jsonio.read_json`), or None."""
    p = sidecar_path(zip_path)
    if not p.exists():
        return None
    return read_json(p, expect=dict)
