"""VecNormalize statistics in a data-only format (JSON), and the opt-in reader of old pickles.

SB3 saves ``VecNormalize`` with ``pickle``, and unpickling a file runs whatever code it names:
a ``vecnormalize.pkl`` from a stranger is a program. This project stores the statistics as a
JSON document instead (``vecnormalize.json`` in a run folder, ``NAME.vecnormalize.json`` for a
shipped agent, ``rl_model_vecnormalize_<N>_steps.json`` for a checkpoint)::

    {"format": "radar-avoid-gym/vecnormalize/1", "obs_rms": {"mean": [...], "var": [...], "count": c},
     "ret_rms": {"mean": m, "var": v, "count": c}, "clip_obs": 10.0, "clip_reward": 10.0,
     "gamma": 0.99, "epsilon": 1e-8, "norm_obs": true, "norm_reward": true}

Reading validates every field (numbers only, shapes, finite, non-negative variances) and never
executes anything. :func:`read_pickle_stats` reads an old pickle only when the caller passes
``trust=True``, with a warning; :func:`convert_pickle` turns a trusted pickle into the JSON file
(``python -m radar_avoid_gym.training.normstats OLD.pkl NEW.json --trust``).
"""

from __future__ import annotations

import math
import pickle
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

FORMAT = "radar-avoid-gym/vecnormalize/1"


class UntrustedPickleError(ValueError):
    """A pickle would have to be loaded, and the caller did not say it trusts it."""


@dataclass(frozen=True)
class NormStats:
    """Running statistics of VecNormalize (Box observations), as plain arrays.

    ``normalize_obs`` is VecNormalize's: ``clip((obs - mean) / sqrt(var + epsilon), +-clip_obs)``.
    """

    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: float = 0.0
    ret_var: float = 1.0
    ret_count: float = 1e-4
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    gamma: float = 0.99
    epsilon: float = 1e-8
    norm_obs: bool = True
    norm_reward: bool = True

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Observations (..., n) -> normalised float32 (unchanged when ``norm_obs`` is off)."""
        obs = np.asarray(obs)
        if not self.norm_obs:
            return obs.astype(np.float32)
        out = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs)
        return out.astype(np.float32)

    # ------------------------------------------------------------------ conversions
    @classmethod
    def from_vecnormalize(cls, vn: Any) -> "NormStats":
        """The statistics of an SB3 ``VecNormalize`` (Box observation spaces only)."""
        rms = vn.obs_rms
        if isinstance(rms, dict):
            raise TypeError("NormStats: dict observation spaces are not supported")
        return cls(
            np.array(rms.mean, dtype=np.float64),
            np.array(rms.var, dtype=np.float64),
            float(rms.count),
            float(np.asarray(vn.ret_rms.mean)),
            float(np.asarray(vn.ret_rms.var)),
            float(vn.ret_rms.count),
            float(vn.clip_obs),
            float(vn.clip_reward),
            float(vn.gamma),
            float(vn.epsilon),
            bool(vn.norm_obs),
            bool(vn.norm_reward),
        )

    def apply_to(self, vn: Any) -> Any:
        """Copy these statistics into an SB3 ``VecNormalize`` (its observation size must match)."""
        n = int(np.prod(vn.obs_rms.mean.shape))
        if n != self.obs_mean.size:
            raise ValueError(f"VecNormalize statistics for {self.obs_mean.size} observations, the env has {n}")
        vn.obs_rms.mean = self.obs_mean.reshape(vn.obs_rms.mean.shape).copy()
        vn.obs_rms.var = self.obs_var.reshape(vn.obs_rms.var.shape).copy()
        vn.obs_rms.count = self.obs_count
        vn.ret_rms.mean = np.float64(self.ret_mean)
        vn.ret_rms.var = np.float64(self.ret_var)
        vn.ret_rms.count = self.ret_count
        vn.clip_obs, vn.clip_reward, vn.gamma, vn.epsilon = self.clip_obs, self.clip_reward, self.gamma, self.epsilon
        vn.norm_obs, vn.norm_reward = self.norm_obs, self.norm_reward
        return vn

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "obs_rms": {"mean": self.obs_mean.tolist(), "var": self.obs_var.tolist(), "count": self.obs_count},
            "ret_rms": {"mean": self.ret_mean, "var": self.ret_var, "count": self.ret_count},
            "clip_obs": self.clip_obs,
            "clip_reward": self.clip_reward,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "norm_obs": self.norm_obs,
            "norm_reward": self.norm_reward,
        }

    @classmethod
    def from_dict(cls, d: Any, where: str = "statistics") -> "NormStats":
        """Validate a parsed document (see the module doc); ``where`` names it in errors."""

        def num(x: Any, name: str, lo: float = -math.inf, lo_open: bool = False) -> float:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not abs(x) <= 1e300:  # NaN, inf, 10**400
                raise ValueError(f"{where}: {name} must be a finite number, got {x!r:.80}")
            if x < lo or (lo_open and x == lo):
                raise ValueError(f"{where}: {name} must be {'>' if lo_open else '>='} {lo}, got {x!r}")
            return float(x)

        def vec(x: Any, name: str, nonneg: bool = False) -> np.ndarray:
            if not isinstance(x, list) or not x:
                raise ValueError(f"{where}: {name} must be a non-empty list of numbers")
            return np.array(
                [num(v, f"{name}[{i}]", 0.0 if nonneg else -math.inf) for i, v in enumerate(x)], dtype=np.float64
            )

        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"{where}: not a {FORMAT} document")
        o, r = d.get("obs_rms"), d.get("ret_rms")
        if not isinstance(o, dict) or not isinstance(r, dict):
            raise ValueError(f"{where}: obs_rms and ret_rms must be objects")
        mean, var = vec(o.get("mean"), "obs_rms.mean"), vec(o.get("var"), "obs_rms.var", nonneg=True)
        if mean.shape != var.shape:
            raise ValueError(f"{where}: obs_rms.mean has {mean.size} entries, obs_rms.var {var.size}")
        for k in ("norm_obs", "norm_reward"):
            if not isinstance(d.get(k), bool):
                raise ValueError(f"{where}: {k} must be true or false, got {d.get(k)!r}")
        return cls(
            mean,
            var,
            num(o.get("count"), "obs_rms.count", 0.0, True),
            num(r.get("mean"), "ret_rms.mean"),
            num(r.get("var"), "ret_rms.var", 0.0),
            num(r.get("count"), "ret_rms.count", 0.0, True),
            num(d.get("clip_obs"), "clip_obs", 0.0, True),
            num(d.get("clip_reward"), "clip_reward", 0.0, True),
            num(d.get("gamma"), "gamma", 0.0),
            num(d.get("epsilon"), "epsilon", 0.0, True),
            d["norm_obs"],
            d["norm_reward"],
        )


def save_stats(stats: Union[NormStats, Any], path: Union[str, Path]) -> Path:
    """Write statistics (a :class:`NormStats` or an SB3 ``VecNormalize``) as JSON, atomically."""
    from radar_avoid_gym.atomic import atomic_write_json

    if not isinstance(stats, NormStats):
        stats = NormStats.from_vecnormalize(stats)
    return atomic_write_json(path, stats.to_dict(), indent=1)


def load_stats(path: Union[str, Path]) -> NormStats:
    """Read and validate a statistics JSON file (bounded, :func:`~radar_avoid_gym.jsonio.read_json`; never runs code)."""
    from radar_avoid_gym.jsonio import read_json

    p = Path(path)
    return NormStats.from_dict(read_json(p, f"{p} (statistics)"), where=str(p))


def read_pickle_stats(path: Union[str, Path], trust: bool = False) -> NormStats:
    """Statistics from an SB3 ``VecNormalize`` pickle -- only with ``trust=True`` (unpickling runs code).

    :raises UntrustedPickleError: without ``trust``; nothing is read then.
    """
    p = Path(path)
    if not trust:
        raise UntrustedPickleError(
            f"{p} is a pickle, and loading a pickle can run any code; pass trust_pickle=True (CLI: --trust-pickle) "
            f"only for a file you trust, or convert it once: python -m radar_avoid_gym.training.normstats {p} "
            f"{p.with_suffix('.json')} --trust"
        )
    warnings.warn(f"unpickling {p} because the caller trusts it (a pickle can run code)", stacklevel=2)
    with open(p, "rb") as f:
        vn = pickle.load(f)  # noqa: S301 - explicitly trusted by the caller
    return NormStats.from_vecnormalize(vn)


def find_stats(json_path: Path, pkl_path: Optional[Path] = None, trust_pickle: bool = False) -> Optional[NormStats]:
    """``json_path`` if present, else the old ``pkl_path`` when trusted (see :func:`read_pickle_stats`), else None."""
    j, k = Path(json_path), (Path(pkl_path) if pkl_path is not None else None)
    if j.exists():
        return load_stats(j)
    if k is not None and k.exists():
        return read_pickle_stats(k, trust=trust_pickle)
    return None


def convert_pickle(pkl: Union[str, Path], out: Union[str, Path], trust: bool = False) -> Path:
    """Convert a trusted VecNormalize pickle into the JSON format."""
    return save_stats(read_pickle_stats(pkl, trust=trust), out)


def main(argv: Optional[Sequence[str]] = None) -> int:
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m radar_avoid_gym.training.normstats",
        description="convert a trusted VecNormalize pickle to the data-only JSON format",
    )
    p.add_argument("pickle", help="the vecnormalize .pkl file (it is unpickled: trust it first)")
    p.add_argument("out", help="the JSON file to write")
    p.add_argument("--trust", action="store_true", help="say that you trust the pickle (required)")
    a = p.parse_args(argv)
    try:
        print(convert_pickle(a.pickle, a.out, trust=a.trust))
    except (ValueError, OSError) as e:
        p.exit(2, f"{p.prog}: error: {e}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
