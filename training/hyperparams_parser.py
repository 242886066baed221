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
"""

from __future__ import annotations

import ast
import math
import re
from typing import Any

ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus", "SELU", "Mish",
               "Identity", "ReLU6", "Hardtanh", "Softsign", "CELU", "PReLU")
OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD", "Adagrad", "Adamax", "NAdam", "RAdam")
_NN_PREFIXES = ("nn", "th.nn", "torch.nn")
_OPTIM_PREFIXES = ("optim", "th.optim", "torch.optim")
_SCHEDULE = re.compile(r"lin_([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")
_ALLOWED = ("numbers, strings, True/False/None, lists, tuples, dicts, dict(key=value), "
            f"nn.<activation> ({', '.join(ACTIVATIONS)}), th.optim.<optimizer> ({', '.join(OPTIMIZERS)}), "
            "lin_<number> schedules")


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
        out[k] = _plain_data(v, k) if k in PLAIN_KEYS else parse_value(v, k)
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
            raise ValueError(f"hyperparameter {key!r}: {bad!r} is not allowed in {value!r}; allowed: {_ALLOWED}") from None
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
