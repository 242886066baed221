"""Reading JSON records that may come from someone else: bounded, data-only, with one-line errors.

Every JSON file the project reads back (a run's ``train_meta.json`` and ``run.json``, checkpoint
records, bench cells and result sets, shipped agents' metadata, statistics) goes through
:func:`read_json`. A file that is too large, nested too deeply, not valid JSON or not of the
expected top-level type raises :class:`RecordError` (a ``ValueError``) whose message names the
file and what is wrong, instead of a ``RecursionError``, ``MemoryError`` or ``KeyError`` deep in a
caller. JSON is data only: reading it runs no code.

The ``expect_*`` helpers check one field of a record and raise :class:`RecordError` naming the
record, the field and the allowed range.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable, Optional, Union

__all__ = [
    "RecordError",
    "MAX_RECORD_BYTES",
    "MAX_RECORD_DEPTH",
    "read_json",
    "parse_json",
    "check_depth",
    "expect_dict",
    "expect_list",
    "expect_int",
    "expect_float",
    "expect_bool",
    "expect_str",
    "expect_keys",
]

#: largest JSON record read back (bytes); the project's own are far below (a bench result set is ~100 kB)
MAX_RECORD_BYTES = 64 * 1024 * 1024
#: deepest nesting of lists and objects accepted in a record (the project's own are below 10)
MAX_RECORD_DEPTH = 64


class RecordError(ValueError):
    """A JSON record is unreadable, malformed or out of range (the message names the file and field)."""


def check_depth(value: Any, what: str, max_depth: int = MAX_RECORD_DEPTH) -> None:
    """Raise :class:`RecordError` if ``value`` nests lists/dicts deeper than ``max_depth`` (iterative walk)."""
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            if d > max_depth:
                raise RecordError(f"{what} is nested deeper than {max_depth} levels")
            stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))


def parse_json(text: Union[str, bytes], what: str, max_depth: int = MAX_RECORD_DEPTH) -> Any:
    """``json.loads(text)`` with the bounds of :func:`read_json`; ``what`` names the source in errors."""
    if len(text) > MAX_RECORD_BYTES:
        raise RecordError(f"{what} is {len(text):,} bytes; at most {MAX_RECORD_BYTES:,} are read")
    try:
        value = json.loads(text)
    except RecursionError:
        raise RecordError(f"{what} is nested deeper than {max_depth} levels") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise RecordError(f"{what} is not valid JSON ({e})") from None
    check_depth(value, what, max_depth)
    return value


def read_json(
    path: Union[str, Path], what: Optional[str] = None, expect: Optional[type] = None, max_depth: int = MAX_RECORD_DEPTH
) -> Any:
    """The JSON value of ``path``, bounded in size and depth; ``expect`` (``dict`` or ``list``) checks its type.

    :raises RecordError: too large, too deep, not JSON, or not of type ``expect``.
    :raises OSError: the file cannot be read (missing, a folder, no permission).
    """
    p = Path(path)
    what = what or str(p)
    size = p.stat().st_size
    if size > MAX_RECORD_BYTES:
        raise RecordError(f"{what} is {size:,} bytes; at most {MAX_RECORD_BYTES:,} are read")
    value = parse_json(p.read_bytes(), what, max_depth)
    if expect is dict:
        expect_dict(value, what)
    elif expect is list:
        expect_list(value, what)
    return value


def _name(what: str, key: Any) -> str:
    return f"{what}: {key!r}" if key is not None else what


def expect_dict(value: Any, what: str, key: Any = None) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise RecordError(f"{_name(what, key)} must be a JSON object, got {type(value).__name__}")
    return value


def expect_list(value: Any, what: str, key: Any = None, max_len: Optional[int] = None) -> list[Any]:
    if not isinstance(value, list):
        raise RecordError(f"{_name(what, key)} must be a JSON list, got {type(value).__name__}")
    if max_len is not None and len(value) > max_len:
        raise RecordError(f"{_name(what, key)} holds {len(value)} entries; at most {max_len} are allowed")
    return value


def expect_keys(
    record: dict[str, Any], what: str, allowed: Iterable[str], required: Iterable[str] = (), note: str = ""
) -> dict[str, Any]:
    """``record`` if it has every key of ``required`` and none outside ``allowed`` (``required`` counts as
    allowed); else :class:`RecordError` naming the missing keys (then ``note``), or the unknown ones."""
    required = list(required)
    missing = [k for k in required if k not in record]
    if missing:
        raise RecordError(f"{what} lacks {', '.join(map(str, missing))}{note}")
    allowed = set(allowed) | set(required)
    unknown = sorted(str(k) for k in record if k not in allowed)
    if unknown:
        raise RecordError(
            f"{what} has unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(sorted(allowed))}"
        )
    return record


def expect_int(value: Any, what: str, key: Any = None, lo: Optional[int] = None, hi: Optional[int] = None) -> int:
    """``value`` as an int if it is a JSON integer (not a bool, not a float) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise RecordError(f"{_name(what, key)} must be an integer{_range(lo, hi)}, got {value!r:.80}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise RecordError(f"{_name(what, key)} must be an integer{_range(lo, hi)}, got {value!r:.80}")
    return int(value)


def expect_float(
    value: Any, what: str, key: Any = None, lo: Optional[float] = None, hi: Optional[float] = None, finite: bool = True
) -> float:
    """``value`` as a float if it is a JSON number (not a bool) in ``[lo, hi]`` (finite unless ``finite=False``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecordError(f"{_name(what, key)} must be a number{_range(lo, hi)}, got {value!r:.80}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range (10**400)
        x = math.inf if value > 0 else -math.inf
    if (finite and not math.isfinite(x)) or math.isnan(x) or (lo is not None and x < lo) or (hi is not None and x > hi):
        raise RecordError(
            f"{_name(what, key)} must be a {'finite ' if finite else ''}number{_range(lo, hi)}, got {value!r:.80}"
        )
    return x


def expect_bool(value: Any, what: str, key: Any = None) -> bool:
    if not isinstance(value, bool):
        raise RecordError(f"{_name(what, key)} must be true or false, got {value!r}")
    return value


def expect_str(
    value: Any, what: str, key: Any = None, allowed: Optional[Iterable[str]] = None, max_len: int = 10_000
) -> str:
    if not isinstance(value, str) or len(value) > max_len:
        raise RecordError(f"{_name(what, key)} must be a string of at most {max_len} characters, got {value!r:.80}")
    if allowed is not None:
        allowed = list(allowed)
        if value not in allowed:
            raise RecordError(f"{_name(what, key)} must be one of {', '.join(allowed)}; got {value!r:.80}")
    return value


def _range(lo: Any, hi: Any) -> str:
    if lo is not None and hi is not None:
        return f" in [{lo}, {hi}]"
    if lo is not None:
        return f" >= {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""
