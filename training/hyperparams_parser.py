"""A whitelist parser for rl-zoo3 style hyperparameter values -- never ``eval``.

rl-zoo3 files write some values as Python source (``policy_kwargs: "dict(net_arch=[64, 64],
activation_fn=nn.Tanh)"``, ``normalize: "{'norm_obs': True}"``, ``learning_rate: lin_3e-4``).
:func:`parse_value` reads them by walking the syntax tree and accepting only:

* numbers (with a sign), strings, ``True``/``False``/``None``;
* lists, tuples, dicts with string keys, and ``dict(key=value, ...)`` of accepted values;
* activation functions and optimisers by name: ``nn.<name>`` (also ``th.nn.``/``torch.nn.``) for
  :data:`ACTIVATIONS`, ``th.optim.<name>``/``torch.optim.<name>`` for :data:`OPTIMIZERS`;
* schedules by name: ``lin_<number>`` (a linear schedule from that value to 0, as in rl-zoo3).

Anything else (a call of any other function, an attribute such as ``torch.os.system``, an
operator, a comprehension, a lambda) raises :class:`ValueError` naming the key; nothing runs.
A string that is not an expression (``MlpPolicy``, ``normal``) stays a string. Values that are
already Python objects (a class or a schedule passed by a caller's code to ``train``) pass as they are.

:func:`check_hyperparams` then checks the *range* of every known key (:data:`RANGES`: a learning
rate > 0 and finite, ``gamma`` in (0, 1], ``net_arch`` layers of 1 to :data:`MAX_LAYER_SIZE` units
and at most :data:`MAX_LAYERS` of them, bounded ``n_steps`` / ``batch_size`` / ``buffer_size``, ...),
so that a bad value is a one-line ``ValueError`` naming the key before any env or model is built;
:func:`check_rllib_hyperparams` applies the same ranges to RLlib's names of the same settings.
"""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path
from typing import Any, Callable, Optional

from radar_avoid_gym.argtypes import count_text

ACTIVATIONS = (
    "ReLU",
    "Tanh",
    "ELU",
    "LeakyReLU",
    "SiLU",
    "GELU",
    "Sigmoid",
    "Softplus",
    "SELU",
    "Mish",
    "Identity",
    "ReLU6",
    "Hardtanh",
    "Softsign",
    "CELU",
    "PReLU",
)
OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD", "Adagrad", "Adamax", "NAdam", "RAdam")
_NN_PREFIXES = ("nn", "th.nn", "torch.nn")
_OPTIM_PREFIXES = ("optim", "th.optim", "torch.optim")
_SCHEDULE = re.compile(r"lin_([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")
_ALLOWED = (
    "numbers, strings, True/False/None, lists, tuples, dicts, dict(key=value), "
    f"nn.<activation> ({', '.join(ACTIVATIONS)}), th.optim.<optimizer> ({', '.join(OPTIMIZERS)}), "
    "lin_<number> schedules"
)


class LinearSchedule:
    """rl-zoo3's ``lin_<x>``: ``progress_remaining * initial`` (``initial`` at the start, 0 at the end)."""

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial

    def __repr__(self) -> str:
        return f"lin_{self.initial:g}"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LinearSchedule) and other.initial == self.initial


def _dotted(node: ast.AST) -> str:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        raise _Reject(node)
    parts.append(node.id)
    return ".".join(reversed(parts))


class _Reject(Exception):
    def __init__(self, node: ast.AST) -> None:
        self.node = node


def _resolve_name(dotted: str, node: ast.AST) -> Any:
    prefix, _, name = dotted.rpartition(".")
    if prefix in _NN_PREFIXES and name in ACTIVATIONS:
        import torch.nn

        return getattr(torch.nn, name)
    if prefix in _OPTIM_PREFIXES and name in OPTIMIZERS:
        import torch.optim

        return getattr(torch.optim, name)
    raise _Reject(node)


def _walk(node: ast.AST) -> Any:
    if isinstance(node, ast.Constant):
        v = node.value
        if v is None or isinstance(v, (bool, str)) or (isinstance(v, (int, float)) and not isinstance(v, complex)):
            if isinstance(v, float) and not math.isfinite(v):
                raise _Reject(node)
            return v
        raise _Reject(node)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _walk(node.operand)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Reject(node)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.List):
        return [_walk(e) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_walk(e) for e in node.elts)
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values):
            if k is None:  # {**x}
                raise _Reject(node)
            key = _walk(k)
            if not isinstance(key, str):
                raise _Reject(k)
            out[key] = _walk(v)
        return out
    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id == "dict") or node.args:
            raise _Reject(node)
        out = {}
        for kw in node.keywords:
            if kw.arg is None:  # dict(**x)
                raise _Reject(node)
            out[kw.arg] = _walk(kw.value)
        return out
    if isinstance(node, (ast.Attribute, ast.Name)):
        return _resolve_name(_dotted(node), node)
    raise _Reject(node)


#: rl-zoo3 keys whose strings name things rl-zoo3 imports itself (kept as strings, never resolved here)
PLAIN_KEYS = ("policy", "env_wrapper", "vec_env_wrapper", "callback", "noise_type", "frame_stack")


def parse_hyperparams(hp: dict) -> dict:
    """Every value of an rl-zoo3 entry through :func:`parse_value` (:data:`PLAIN_KEYS` checked as data only)."""
    out = {}
    for k, v in hp.items():
        if not isinstance(k, str):
            raise ValueError(f"hyperparameter names must be strings, got {k!r}")
        check_size(v, f"hyperparameter {k!r}")
        out[k] = _plain_data(v, k) if k in PLAIN_KEYS else parse_value(v, k)
        check_size(out[k], f"hyperparameter {k!r}")  # a short string may parse to a long list
    return out


def _plain_data(value: Any, key: str) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain_data(v, key) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain_data(v, key) for k, v in value.items()}
    raise ValueError(f"hyperparameter {key!r}: a {type(value).__name__} value is not allowed")


def parse_value(value: Any, key: str = "hyperparameter") -> Any:
    """A hyperparameter value from YAML or the command line, parsed by the whitelist (module doc).

    :raises ValueError: naming ``key`` and the rejected part, for anything outside the whitelist.
    """
    if isinstance(value, str):
        text = value.strip()
        m = _SCHEDULE.fullmatch(text)
        if m:
            return LinearSchedule(float(m.group(1)))
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            return value
        if isinstance(tree.body, ast.Name) and tree.body.id not in ("True", "False", "None"):
            return value  # a plain word: MlpPolicy, normal, ...
        if isinstance(tree.body, ast.Constant) and isinstance(tree.body.value, str):
            return value
        try:
            return _walk(tree.body)
        except _Reject as r:
            bad = ast.unparse(r.node) if isinstance(r.node, ast.AST) else str(r.node)
            raise ValueError(
                f"hyperparameter {key!r}: {bad!r} is not allowed in {value!r}; allowed: {_ALLOWED}"
            ) from None
    return _check_plain(value, key)


def _check_plain(value: Any, key: str) -> Any:
    """YAML values: only numbers, strings, bools, None, lists and dicts of those (strings parsed inside dicts/lists)."""
    if value is None or isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, str):
        return parse_value(value, key)
    if isinstance(value, (list, tuple)):
        return type(value)(_check_plain(v, key) for v in value)
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"hyperparameter {key!r}: dict keys must be strings, got {k!r}")
            out[k] = _check_plain(v, f"{key}.{k}")
        return out
    if callable(value):  # a class or schedule passed from Python by the caller's own code (not a string)
        return value
    raise ValueError(f"hyperparameter {key!r}: a {type(value).__name__} value is not allowed; allowed: {_ALLOWED}")


def to_jsonable(value: Any) -> Any:
    """A parsed value written back as data (classes by dotted name, schedules as ``lin_<x>``)."""
    if isinstance(value, LinearSchedule):
        return repr(value)
    if isinstance(value, type):
        mod = "nn" if value.__module__.startswith("torch.nn") else "th.optim"
        return f"{mod}.{value.__name__}"
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value


# ----------------------------------------------------------------------------------- value ranges
#: the largest step count a hyperparameter (``n_timesteps``, ``learning_starts``) may name
MAX_STEPS = 10**10
#: the largest size of one layer of ``net_arch`` (and of ``lstm_hidden_size``), and the most layers
MAX_LAYER_SIZE = 4096
MAX_LAYERS = 16
#: the most weights between the hidden layers of one network (4 layers of 4096 units: 50 million)
MAX_HIDDEN_WEIGHTS = 3 * 4096 * 4096
#: the most stacked observations (``frame_stack``)
MAX_FRAME_STACK = 64
#: the largest PPO rollout (``n_steps``), minibatch (``batch_size``) and replay buffer (``buffer_size``)
MAX_N_STEPS = 2**20
MAX_BATCH_SIZE = 2**20
MAX_BUFFER_SIZE = 10**7
#: the largest number of nodes and the deepest nesting of one hyperparameter value
MAX_VALUE_NODES = 10_000
MAX_VALUE_DEPTH = 16
#: keys ``train`` sets itself (a hyperparameter of that name would clash with its own argument)
RESERVED_KEYS = ("env", "seed", "verbose", "device", "tensorboard_log", "_init_setup_model")
#: algorithms whose ``batch_size`` must be at least 2 (SB3 normalises advantages over a minibatch)
ON_POLICY = ("ppo", "recurrent-ppo")


def _err(key: str, want: str, value: Any) -> ValueError:
    return ValueError(f"hyperparameter {key!r} must be {want}, got {_short(value)}")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _int(lo: int, hi: int):
    def check(v: Any, key: str) -> int:
        want = f"an integer in [{lo}, {count_text(hi)}]"
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)  # 1e4 from the command line
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise _err(key, want, v)
        return v

    return check


def _num(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False, hi_open: bool = False):
    if math.isfinite(lo) and math.isfinite(hi):
        want = f"a finite number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    elif math.isfinite(lo):
        want = f"a finite number {'>' if lo_open else '>='} {lo:g}"
    else:
        want = "a finite number"

    def check(v: Any, key: str) -> Any:
        if not _is_num(v) or not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            raise _err(key, want, v)
        return v

    return check


def _positive_or_schedule(v: Any, key: str) -> Any:
    """A number > 0 or ``lin_<x>`` with ``x > 0`` (learning rates, clip ranges); a caller's own callable passes."""
    if isinstance(v, LinearSchedule):
        if not (math.isfinite(v.initial) and v.initial > 0):
            raise _err(key, "a finite number > 0 or lin_<x> with x > 0", v)
        return v
    if callable(v) and not isinstance(v, type):
        return v
    return _num(0.0, lo_open=True)(v, key) if _is_num(v) else _fail(key, "a finite number > 0 or lin_<x> with x > 0", v)


def _fail(key: str, want: str, v: Any) -> Any:
    raise _err(key, want, v)


def _optional(check):
    def opt(v: Any, key: str) -> Any:
        return None if v is None else check(v, key)

    return opt


def _bool(v: Any, key: str) -> bool:
    if not isinstance(v, bool):
        raise _err(key, "true or false", v)
    return v


def _choice(*allowed: Any):
    def check(v: Any, key: str) -> Any:
        if v not in allowed:
            raise _err(key, "one of " + ", ".join(map(str, allowed)), v)
        return v

    return check


def _ent_coef(v: Any, key: str) -> Any:
    """PPO: a number >= 0; SAC: also ``auto`` or ``auto_<x>`` (learned, starting at ``x > 0``)."""
    if isinstance(v, str):
        m = re.fullmatch(r"auto(?:_(.+))?", v)
        try:
            ok = m is not None and (m.group(1) is None or (math.isfinite(float(m.group(1))) and float(m.group(1)) > 0))
        except ValueError:
            ok = False
        if not ok:
            raise _err(key, "a finite number >= 0, auto or auto_<x> with x > 0", v)
        return v
    return _num(0.0)(v, key)


def _train_freq(v: Any, key: str) -> Any:
    if isinstance(v, (list, tuple)):
        if len(v) != 2 or v[1] not in ("step", "episode"):
            raise _err(key, "an integer >= 1 or [n, 'step' | 'episode']", v)
        return type(v)((_int(1, 10**6)(v[0], key), v[1]))
    return _int(1, 10**6)(v, key)


def _layers(v: Any, key: str) -> list:
    if not isinstance(v, (list, tuple)) or len(v) > MAX_LAYERS:
        raise _err(key, f"a list of at most {MAX_LAYERS} layer sizes, each in [1, {MAX_LAYER_SIZE}]", v)
    sizes = [_int(1, MAX_LAYER_SIZE)(x, key) for x in v]
    weights = sum(a * b for a, b in zip(sizes, sizes[1:]))
    if weights > MAX_HIDDEN_WEIGHTS:
        raise ValueError(
            f"hyperparameter {key!r}: layers {sizes} hold {weights:,} weights between them; at most "
            f"{MAX_HIDDEN_WEIGHTS:,} (fewer or narrower layers)"
        )
    return sizes


def _net_arch(v: Any, key: str) -> Any:
    """``[64, 64]`` (shared sizes) or ``dict(pi=[...], vf=[...])`` / ``dict(pi=[...], qf=[...])``."""
    if isinstance(v, dict):
        bad = sorted(set(v) - {"pi", "vf", "qf"})
        if bad:
            raise ValueError(f"hyperparameter {key!r}: unknown key(s) {', '.join(map(repr, bad))}; allowed: pi, vf, qf")
        return {k: _layers(x, f"{key}.{k}") for k, x in v.items()}
    return _layers(v, key)


def _torch_class(names: tuple, base: str):
    def check(v: Any, key: str) -> Any:
        if not (isinstance(v, type) and v.__name__ in names and v.__module__.startswith(base)):
            raise _err(
                key, f"one of {', '.join(f'nn.{n}' if base == 'torch.nn' else f'th.optim.{n}' for n in names)}", v
            )
        return v

    return check


def _number_dict(v: Any, key: str) -> dict:
    """Keyword arguments of plain numbers and flags (``optimizer_kwargs``, ``lstm_kwargs``)."""
    if not isinstance(v, dict):
        raise _err(key, "a dict of numbers and flags", v)
    for k, x in v.items():
        items = x if isinstance(x, (list, tuple)) else [x]
        if not all(isinstance(i, bool) or (_is_num(i) and math.isfinite(i)) for i in items) or len(items) > 16:
            raise _err(f"{key}.{k}", "a finite number, a flag or a short list of numbers", x)
    return v


POLICY_KWARGS: dict[str, Callable[[Any, str], Any]] = {
    "net_arch": _net_arch,
    "activation_fn": _torch_class(ACTIVATIONS, "torch.nn"),
    "ortho_init": _bool,
    "log_std_init": _num(-20.0, 20.0),
    "full_std": _bool,
    "use_expln": _bool,
    "squash_output": _bool,
    "share_features_extractor": _bool,
    "normalize_images": _bool,
    "optimizer_class": _torch_class(OPTIMIZERS, "torch.optim"),
    "optimizer_kwargs": _number_dict,
    "n_critics": _int(1, 16),
    "lstm_hidden_size": _int(1, MAX_LAYER_SIZE),
    "n_lstm_layers": _int(1, MAX_LAYERS),
    "shared_lstm": _bool,
    "enable_critic_lstm": _bool,
    "lstm_kwargs": _number_dict,
    "clip_mean": _num(0.0, lo_open=True),
}


def _checked_kwargs(v: dict, key: str, checks: dict[str, Callable[[Any, str], Any]]) -> dict:
    """Each entry of the dict ``v`` through its check in ``checks``; an unknown key is a ``ValueError``."""
    bad = sorted(set(v) - set(checks))
    if bad:
        raise ValueError(
            f"hyperparameter {key!r}: unknown key(s) {', '.join(map(repr, bad))}; allowed: {', '.join(checks)}"
        )
    return {k: checks[k](x, f"{key}.{k}") for k, x in v.items()}


def _policy_kwargs(v: Any, key: str) -> dict:
    if not isinstance(v, dict):
        raise _err(key, "a dict of policy arguments, e.g. dict(net_arch=[64, 64])", v)
    return _checked_kwargs(v, key, POLICY_KWARGS)


NORMALIZE_KWARGS: dict[str, Callable[[Any, str], Any]] = {
    "norm_obs": _bool,
    "norm_reward": _bool,
    "clip_obs": _num(0.0, lo_open=True),
    "clip_reward": _num(0.0, lo_open=True),
    "gamma": _num(0.0, 1.0, lo_open=True),
    "epsilon": _num(0.0, 1.0, lo_open=True),
}


def _normalize(v: Any, key: str) -> Any:
    """``True``/``False`` or the ``VecNormalize`` keywords of :data:`NORMALIZE_KWARGS`."""
    if isinstance(v, bool):
        return v
    if not isinstance(v, dict):
        raise _err(key, "true, false or a dict of VecNormalize arguments (norm_obs, norm_reward, ...)", v)
    return _checked_kwargs(v, key, NORMALIZE_KWARGS)


def _env_wrapper(v: Any, key: str) -> Any:
    """Only the shield (``radar-avoid train --shield``); other rl-zoo3 wrappers are not applied by ``train``."""
    items = v if isinstance(v, list) else [v]
    for w in items:
        if not (isinstance(w, str) and w.rsplit(".", 1)[-1] == "ShieldWrapper"):
            raise _err(
                key, "radar_avoid_gym.training.shield.ShieldWrapper (the only wrapper train applies; use --shield)", w
            )
    return v


def _unsupported(v: Any, key: str) -> Any:
    raise ValueError(f"hyperparameter {key!r} is not applied by radar-avoid train (only rl-zoo3 reads it); remove it")


#: the range of each known hyperparameter, checked by :func:`check_hyperparams` (others pass unchecked
#: here; ``train`` refuses names its algorithm does not take)
RANGES: dict[str, Callable[[Any, str], Any]] = {
    # rl-zoo3 keys
    "n_envs": lambda v, k: _int(1, _max_num_envs())(v, k),
    "n_timesteps": _num(1.0, float(MAX_STEPS)),
    "policy": lambda v, k: v if isinstance(v, str) and v else _fail(k, "a policy name such as MlpPolicy", v),
    "normalize": _normalize,
    "normalize_kwargs": _normalize,
    "frame_stack": _optional(_int(0, MAX_FRAME_STACK)),
    "env_wrapper": _optional(_env_wrapper),
    "vec_env_wrapper": _optional(_unsupported),
    "callback": _optional(_unsupported),
    "noise_type": _optional(_choice("normal")),
    "noise_std": _num(0.0, 10.0),
    # model arguments
    "learning_rate": _positive_or_schedule,
    "gamma": _num(0.0, 1.0, lo_open=True),
    "gae_lambda": _num(0.0, 1.0),
    "n_steps": _int(1, MAX_N_STEPS),
    "batch_size": _int(1, MAX_BATCH_SIZE),
    "n_epochs": _int(1, 10_000),
    "clip_range": _positive_or_schedule,
    "clip_range_vf": _optional(_positive_or_schedule),
    "ent_coef": _ent_coef,
    "vf_coef": _num(0.0),
    "max_grad_norm": _num(0.0, lo_open=True),
    "target_kl": _optional(_num(0.0, lo_open=True)),
    "normalize_advantage": _bool,
    "use_sde": _bool,
    "sde_sample_freq": _int(-1, MAX_N_STEPS),
    "use_sde_at_warmup": _bool,
    "stats_window_size": _int(1, 10**6),
    "buffer_size": _int(1, MAX_BUFFER_SIZE),
    "learning_starts": _int(0, MAX_STEPS),
    "tau": _num(0.0, 1.0, lo_open=True),
    "train_freq": _train_freq,
    "gradient_steps": _int(-1, 10_000),
    "optimize_memory_usage": _bool,
    "target_update_interval": _int(1, 10**9),
    "target_entropy": lambda v, k: v if v == "auto" else _num()(v, k),
    "policy_delay": _int(1, 10_000),
    "target_policy_noise": _num(0.0),
    "target_noise_clip": _num(0.0),
    "policy_kwargs": _policy_kwargs,
}


def _max_num_envs() -> int:
    from radar_avoid_gym.envs.vector import MAX_NUM_ENVS

    return MAX_NUM_ENVS


def check_size(value: Any, what: str, max_nodes: int = MAX_VALUE_NODES, max_depth: int = MAX_VALUE_DEPTH) -> None:
    """Refuse a value of more than ``max_nodes`` lists/dicts/items or nested deeper than ``max_depth``.

    An iterative walk: a YAML file's aliases (a "billion laughs" of shared lists) or a deep nest
    end here with a ``ValueError`` naming ``what`` rather than hours of walking or a ``RecursionError``.
    """
    stack, n = [(value, 1)], 0
    while stack:
        v, d = stack.pop()
        n += 1
        if n > max_nodes:
            raise ValueError(f"{what} holds more than {max_nodes:,} values")
        if isinstance(v, (list, tuple, dict)):
            if d > max_depth:
                raise ValueError(f"{what} is nested deeper than {max_depth} levels")
            stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
            if isinstance(v, dict):
                stack.extend((c, d + 1) for c in v)


#: the largest YAML file read (a hyperparameter or sweep file is a few kB), and the most values it may hold
MAX_YAML_BYTES = 4 * 1024 * 1024
MAX_YAML_NODES = 200_000


def read_yaml(path: Any, what: str) -> Any:
    """``yaml.safe_load`` of the file ``path``, bounded, with one-line errors naming ``what`` and the file.

    :raises ValueError: the file is missing or unreadable, too large, not valid YAML (a syntax error,
        a ``!!python/...`` or other tag that safe YAML does not construct), nested too deeply or holding
        too many values (aliases included).
    """
    import yaml

    from radar_avoid_gym.argtypes import one_line

    p = Path(path)
    try:
        if p.stat().st_size > MAX_YAML_BYTES:
            raise ValueError(f"{what} {str(p)!r} is {p.stat().st_size:,} bytes; at most {MAX_YAML_BYTES:,} are read")
        text = p.read_bytes()
    except OSError as e:
        raise ValueError(f"{what} {str(p)!r} cannot be read: {e.strerror or e}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{what} {str(p)!r} is not valid YAML ({one_line(e, 300)})") from None
    except RecursionError:
        raise ValueError(f"{what} {str(p)!r} is nested too deeply") from None
    except (ValueError, UnicodeDecodeError, OverflowError) as e:  # a bad number or text encoding in a tagged scalar
        raise ValueError(f"{what} {str(p)!r} holds a value safe YAML cannot read ({one_line(e, 300)})") from None
    check_size(data, f"{what} {str(p)!r}", MAX_YAML_NODES, 64)
    return data


def check_hyperparams(hp: dict, algo: Optional[str] = None) -> dict:
    """Range checks of parsed hyperparameters by key (:data:`RANGES`); integral floats of integer keys become ints.

    :param algo: the algorithm (on-policy ones need ``batch_size >= 2``).
    :raises ValueError: naming the key, the allowed range and the value.
    """
    out = {}
    for k, v in hp.items():
        if k in RESERVED_KEYS:
            raise ValueError(f"hyperparameter {k!r} is set by radar-avoid train itself (its own options); remove it")
        if k == "batch_size" and algo in ON_POLICY:  # SB3 normalises advantages over each minibatch
            out[k] = _int(2, MAX_BATCH_SIZE)(v, k)
        else:
            out[k] = RANGES[k](v, k) if k in RANGES else v
    return out


#: RLlib PPO keywords that mean what an SB3 key means (the same range applies)
RLLIB_SAME_AS = {
    "gamma": "gamma",
    "lr": "learning_rate",
    "lambda_": "gae_lambda",
    "clip_param": "clip_range",
    "vf_clip_param": "clip_range",
    "entropy_coeff": "ent_coef",
    "vf_loss_coeff": "vf_coef",
    "num_epochs": "n_epochs",
    "minibatch_size": "batch_size",
    "grad_clip": "max_grad_norm",
    "n_envs": "n_envs",
    "n_timesteps": "n_timesteps",
    "kl_coeff": "vf_coef",
    "kl_target": "target_kl",
    "use_kl_loss": "use_sde",
    "fcnet_hiddens": "_layers",
    "train_batch_size_per_learner": "n_steps",
}
RLLIB_ACTIVATIONS = ("tanh", "relu", "swish", "silu", "elu", "linear")


def check_rllib_hyperparams(hp: dict) -> dict:
    """The ranges of :func:`check_hyperparams` for RLlib's names of the same settings (:data:`RLLIB_SAME_AS`).

    :raises ValueError: naming the key, the allowed range and the value.
    """
    out = {}
    for k, v in hp.items():
        check_size(v, f"hyperparameter {k!r}")
        same = RLLIB_SAME_AS.get(k)
        if k == "fcnet_activation":
            out[k] = _choice(*RLLIB_ACTIVATIONS)(v, k)
        elif same == "_layers":
            out[k] = _layers(v, k)
        elif same == "learning_rate" and isinstance(v, list):  # RLlib's schedule: [[step, value], ...]
            for pair in v:
                if not (isinstance(pair, (list, tuple)) and len(pair) == 2):
                    raise _err(k, "a number > 0 or a list of [step, value > 0] pairs", v)
                _int(0, MAX_STEPS)(pair[0], k)
                _num(0.0, lo_open=True)(pair[1], k)
            out[k] = v
        elif same == "clip_range" or same == "max_grad_norm":
            out[k] = _optional(_num(0.0, lo_open=True))(v, k)
        elif same is not None:
            out[k] = RANGES[same](v, k)
        else:
            out[k] = v
    if "minibatch_size" in out:
        out["minibatch_size"] = _int(2, MAX_BATCH_SIZE)(out["minibatch_size"], "minibatch_size")
    return out
