"""Shipped agents: small trained models inside the package (``training/agents/``).

Each agent ``NAME`` is three files: ``NAME.zip`` (the SB3 model), ``NAME.vecnormalize.json``
(VecNormalize statistics in a data-only format, :mod:`.normstats`, when used) and ``NAME.json`` (metadata: env id, algo, whether the shield and frame
stacking are part of the policy, the exact training command, seed, timesteps, training wall time
and its evaluation on the default suite).

``load_agent(name)`` returns an :class:`AgentPolicy` with SB3's ``predict``: it applies the
observation stack of training (frame stack, then VecNormalize's observation statistics), the
model, for residual agents the law it corrects (:mod:`.residual`: ``sat(law(obs) + scale * action)``),
and, for shielded agents, the shield (eqs. 6-8) on the raw observation.

Batched use: ``predict`` takes (N, obs) arrays (one row per env of a vector env) as well as a
single observation. Frame stacking keeps one stack per row; a row whose ``episode_start`` is
True starts a new stack (zeros, then its observation), as SB3's ``VecFrameStack`` does at a
reset. The evaluation harness passes ``episode_start`` (all True at the first step of each
wave, where it resets every env). A caller that passes no ``episode_start`` must call
:meth:`AgentPolicy.reset` between episodes.

Shipping (``python -m radar_avoid_gym.training.agents RUN_DIR NAME [--best] [--dest FOLDER]``) copies a
training run into ``FOLDER`` (default ``./agents`` under the current directory, :data:`DEFAULT_DEST`;
:func:`ship` called without ``dest`` writes to the package's own store) and adds its evaluation on held-out seeds (:data:`HELDOUT_SEED_BASE`: neither training,
nor the evaluations during training, nor the bench use them).

Loading unpickles nothing: every loader (:func:`load_agent`, :func:`load_agent_from`,
:func:`load_run`, shipping) reads the metadata through :func:`read_meta` (bounded JSON, every
field the loaders use checked by :func:`validate_meta`) and the model through
:func:`~.modelio.load_model_safely`, from its model record (``NAME.json``'s ``"model"`` entry for an
agent, ``model.json`` / ``best_model.json`` beside a run's zip). A zip without a record (an older
run) loads only with ``trust_pickle=True`` (CLI ``--trust-pickle``): SB3's own load, with a warning.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any, Optional

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym.argtypes import OneLineParser, int_in, one_line
from radar_avoid_gym.atomic import atomic_write_bytes, atomic_write_json, check_writable
from radar_avoid_gym.jsonio import RecordError

from .envs import env_info, gym_kwargs
from .meta import (
    check_name,  # noqa: F401  (re-exported)
    read_meta,
    validate_meta,
)
from .modelio import load_model, load_model_trusted, model_record, read_sidecar, sidecar_path
from .normstats import find_stats, save_stats
from .residual import ResidualCombiner, ResidualSpec
from .rllib_backend import (
    BEST_CHECKPOINT,
    FINAL_CHECKPOINT,
    MODULE_RECORD,
    MODULE_STATE,
    OBS_FILTER,
    RLlibPolicy,
    load_checkpoint,
    load_rllib_run,
)
from .seeds import HELDOUT_SEED_BASE  # noqa: F401  (re-exported: the seeds of the stored held-out evaluation)
from .shield import MemoryShield, ShieldParams, layout_for, shield_actions
from .suites import heldout_eval

#: where ``python -m radar_avoid_gym.training.agents`` writes a shipped agent unless ``--dest`` says otherwise
#: (a folder under the current directory; :func:`load_agent_from` loads from it)
DEFAULT_DEST = "agents"


def agents_dir() -> Path:
    return Path(str(resources.files("radar_avoid_gym.training") / "agents"))


def list_agents() -> list[str]:
    """Names of the shipped agents (sorted)."""
    d = agents_dir()
    return sorted(p.stem for p in d.glob("*.json") if (d / f"{p.stem}.zip").exists())


def agent_info(name: str) -> dict:
    """The metadata of a shipped agent."""
    check_name(name)
    p = agents_dir() / f"{name}.json"
    if not p.exists():
        raise KeyError(f"unknown agent {name!r}; shipped: {', '.join(list_agents()) or 'none'}")
    return read_meta(p)


def agent_files(name: str) -> list[Path]:
    """The files of the shipped agent ``name`` that exist (model, statistics, metadata)."""
    check_name(name)
    d = agents_dir()
    return [p for p in (d / f"{name}.zip", d / f"{name}.vecnormalize.json", d / f"{name}.json") if p.exists()]


class AgentPolicy:
    """A trained model as a policy on raw env observations, SB3 ``predict`` signature.

    :param model: an SB3 model or policy (``predict``).
    :param meta: metadata (``env_id``, ``algo``, ``shield``, ``frame_stack``, ...), checked by
        :func:`validate_meta` (the loaders pass it checked, with ``bins`` and ``shield_params`` of the env).
    :param vecnormalize: observation statistics with ``normalize_obs`` (a :class:`~.normstats.NormStats`
        or an SB3 VecNormalize), or None.
    """

    def __init__(self, model: Any, meta: dict, vecnormalize: Any = None) -> None:
        meta = validate_meta(meta, str(meta.get("name", "agent metadata")) if isinstance(meta, dict) else "metadata")
        self.model = model
        self.meta = meta
        self.name = meta.get("name", "agent")
        self.vecnormalize = vecnormalize
        self.frame_stack = int(meta.get("frame_stack") or 0)
        self.recurrent = meta.get("algo") == "recurrent-ppo"
        self.dim = int(meta.get("dim", 2 if "2D" in meta.get("env_id", "") else 3))
        self.bins = int(meta.get("bins", 1))
        self.params = ShieldParams(**meta["shield_params"]) if meta.get("shield_params") else ShieldParams()
        self.layout = layout_for(self.dim, self.bins, self.params)
        self.shield = bool(meta.get("shield"))
        #: a run trained with the memory shield in the loop flies with it (its memory: one row per observation row)
        self.memory = MemoryShield(self.dim, self.bins, self.params) if meta.get("memory_shield") else None
        self.residual = ResidualSpec.from_meta(meta.get("residual"))
        self._combiner = self._make_combiner() if self.residual is not None else None
        self._stack: Optional[np.ndarray] = None

    def _make_combiner(self):
        env = gym.make(self.meta["env_id"], **gym_kwargs(self.meta.get("env_kwargs")))
        try:
            return ResidualCombiner.for_env(self.residual, env, seed=int(self.meta.get("seed") or 0))
        finally:
            env.close()

    def reset(self, seed: Optional[int] = None) -> None:
        """Forget the frame stacks and the residual law's state (the next call starts new episodes)."""
        self._stack = None
        if self._combiner is not None:
            self._combiner.reset()
        if self.memory is not None:
            self.memory.reset()

    def _stacked(self, obs: np.ndarray, episode_start: Optional[np.ndarray]) -> np.ndarray:
        if self.frame_stack <= 1:
            return obs
        n = obs.shape[1]
        if self._stack is None or self._stack.shape[0] != obs.shape[0]:
            self._stack = np.zeros((obs.shape[0], n * self.frame_stack), dtype=np.float32)
        if episode_start is not None:
            self._stack[np.asarray(episode_start, dtype=bool)] = 0.0
        self._stack = np.concatenate([self._stack[:, n:], obs], axis=1)
        return self._stack

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        raw = np.atleast_2d(obs)
        x = self._stacked(raw, episode_start)
        if self.vecnormalize is not None:
            x = self.vecnormalize.normalize_obs(x).astype(np.float32)
        if self.recurrent:
            es = np.ones(len(x), dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
            act, state = self.model.predict(x, state=state, episode_start=es, deterministic=deterministic)
        else:
            act, _ = self.model.predict(x, deterministic=deterministic)
            state = None
        act = np.clip(np.asarray(act, dtype=np.float32).reshape(len(x), -1), -1.0, 1.0)
        if self._combiner is not None:
            act = self._combiner(raw, act, episode_start)
        if self.memory is not None:
            act = self.memory(raw, act, episode_start)
        elif self.shield:
            act = shield_actions(raw, act, self.layout, self.params)
        return (act[0] if single else act), state


def _env_facts(meta: dict, what: str) -> dict:
    """``meta`` with ``bins`` and ``shield_params`` of its env (built once with its ``env_kwargs``), checked against them.

    :raises RecordError: the env refuses the kwargs, or ``bins`` differs from the env's.
    """
    m = dict(meta)
    try:
        info = env_info(m["env_id"], m["env_kwargs"])
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, ArithmeticError) as e:
        msg = " ".join(str(e).split())
        raise RecordError(
            f"{what}: 'env_kwargs' are refused by {m['env_id']} ({type(e).__name__}: {msg:.300})"
        ) from None
    if m.get("bins") is not None and m["bins"] != info["bins"]:
        raise RecordError(f"{what}: 'bins' is {m['bins']}, but its env (env_kwargs) has {info['bins']} radar bins")
    m["bins"] = info["bins"]
    if m.get("shield_params") is None:
        m["shield_params"] = info["params"].as_dict()
    m["_obs_size"] = info["obs_size"]
    return m


def _policy(
    zip_path: Path,
    stats: Any,
    meta: dict,
    record: Optional[dict],
    what: str,
    trust_pickle: bool = False,
    record_what: Optional[str] = None,
) -> AgentPolicy:
    """The :class:`AgentPolicy` of a model zip, its statistics and its metadata (validated), loaded without unpickling.

    ``record`` is the zip's model record (``record_what`` names it in errors); None loads with SB3's
    own load only when ``trust_pickle``. ``what`` names the metadata.
    """
    m = _env_facts(validate_meta(meta, what), what)
    obs_size = m.pop("_obs_size")
    model = load_model(zip_path, record, m["algo"], trust_pickle=trust_pickle, what=record_what or f"{what}: 'model'")
    want = (obs_size * max(1, m["frame_stack"]),)
    got = tuple(model.observation_space.shape)
    if got != want:
        raise RecordError(
            f"{zip_path}: the model observes shape {list(got)}, but {m['env_id']} with frame_stack "
            f"{m['frame_stack']} gives {list(want)} ({what})"
        )
    if tuple(model.action_space.shape) != (m["dim"],):
        raise RecordError(
            f"{zip_path}: the model acts in shape {list(model.action_space.shape)}, the env in [{m['dim']}] ({what})"
        )
    if stats is not None and tuple(np.shape(stats.obs_mean)) != want:
        raise RecordError(
            f"{what}: the statistics are of observation shape {list(np.shape(stats.obs_mean))}, "
            f"the model's {list(want)}"
        )
    return AgentPolicy(model, m, stats)


def _load(
    zip_path: Path,
    stats_json: Path,
    stats_pkl: Optional[Path],
    meta: dict,
    record: Optional[dict],
    what: str,
    trust_pickle: bool = False,
    record_what: Optional[str] = None,
) -> AgentPolicy:
    """Model ``zip_path`` with its model ``record``, the statistics ``stats_json`` (or the old ``stats_pkl``, when trusted)."""
    meta = validate_meta(meta, what)
    if not zip_path.exists():
        raise FileNotFoundError(f"no model file {zip_path}")
    if meta.get("backend") == "rllib":
        return _load_rllib_zip(zip_path, meta, what)
    stats = find_stats(stats_json, stats_pkl, trust_pickle=trust_pickle)
    if stats is None and meta.get("normalize"):
        raise FileNotFoundError(f"{zip_path} was trained with VecNormalize but {stats_json} is missing")
    return _policy(zip_path, stats, meta, record, what, trust_pickle, record_what)


#: the files of an RLlib agent's zip in a store: its policy module's record and weights, and the observation
#: statistics of a normalising run (:mod:`.rllib_backend`); read as data, the actor rebuilt without Ray
RLLIB_MEMBERS = (MODULE_RECORD, MODULE_STATE, OBS_FILTER)
#: the most bytes one member of an RLlib agent's zip may hold
MAX_RLLIB_MEMBER_BYTES = 64 * 1024 * 1024


def _pack_rllib(checkpoint: Path, what: str) -> bytes:
    """The zip of an RLlib checkpoint's :data:`RLLIB_MEMBERS` (fixed timestamps: the same files give the same bytes)."""
    if not (checkpoint / MODULE_RECORD).exists():
        raise RecordError(
            f"{checkpoint} has no {MODULE_RECORD}: only a checkpoint with its module record ships ({what})"
        )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for n in RLLIB_MEMBERS:
            if (checkpoint / n).exists():
                z.writestr(zipfile.ZipInfo(n, date_time=(1980, 1, 1, 0, 0, 0)), (checkpoint / n).read_bytes())
    return buf.getvalue()


def _load_rllib_zip(zip_path: Path, meta: dict, what: str) -> RLlibPolicy:
    """The policy of an RLlib agent's zip (:func:`_pack_rllib`): its members checked by name and size, the
    actor rebuilt as plain torch (:func:`.rllib_backend.load_checkpoint`; Ray need not be installed).

    :raises RecordError: not a zip, a member of another name, a missing record or weights, a member too large.
    """
    m = _env_facts(meta, what)
    m.pop("_obs_size")
    try:
        with zipfile.ZipFile(zip_path) as z:
            infos = z.infolist()
            names = [i.filename for i in infos]
            other = sorted(set(names) - set(RLLIB_MEMBERS))
            if other or len(set(names)) != len(names):
                raise RecordError(
                    f"{zip_path}: an RLlib agent's zip holds only {', '.join(RLLIB_MEMBERS)}; found {other or names}"
                )
            for n in (MODULE_RECORD, MODULE_STATE):
                if n not in names:
                    raise RecordError(f"{zip_path}: {n} is missing ({what})")
            for i in infos:
                if i.file_size > MAX_RLLIB_MEMBER_BYTES:
                    raise RecordError(
                        f"{zip_path}: {i.filename} is {i.file_size:,} bytes; at most {MAX_RLLIB_MEMBER_BYTES:,}"
                    )
            with tempfile.TemporaryDirectory() as t:
                for i in infos:
                    (Path(t) / i.filename).write_bytes(z.read(i))
                return load_checkpoint(Path(t), m)
    except (zipfile.BadZipFile, EOFError) as e:
        raise RecordError(f"{zip_path} is not a readable zip ({e})") from None


def load_agent(name: str, trust_pickle: bool = False) -> AgentPolicy:
    """The shipped agent ``name`` as a policy with SB3's ``predict`` (see :func:`list_agents`).

    The model is rebuilt from the record in ``NAME.json`` (nothing is unpickled). ``trust_pickle``:
    also accept statistics stored as an old ``NAME.pkl`` and a zip without a record (both
    unpickled, with a warning).
    """
    meta = agent_info(name)
    d = agents_dir()
    return _load(
        d / f"{name}.zip",
        d / f"{name}.vecnormalize.json",
        d / f"{name}.pkl",
        meta,
        meta.get("model"),
        str(d / f"{name}.json"),
        trust_pickle,
    )


def load_agent_from(store: str | Path, name: str, trust_pickle: bool = False) -> AgentPolicy:
    """The agent ``name`` of another agent store (a folder written by :func:`ship` with ``dest``); see :func:`load_agent`."""
    check_name(name)
    d = Path(store)
    p = d / f"{name}.json"
    if not p.exists():
        raise KeyError(f"no agent {name!r} in {d}")
    meta = read_meta(p)
    return _load(
        d / f"{name}.zip",
        d / f"{name}.vecnormalize.json",
        d / f"{name}.pkl",
        meta,
        meta.get("model"),
        str(p),
        trust_pickle,
    )


def load_run(run_dir: str, best: bool = False, trust_pickle: bool = False) -> AgentPolicy:
    """A policy from a ``radar-avoid train`` output folder (``model.zip`` or ``best_model.zip``).

    The model is rebuilt from its record (``model.json`` / ``best_model.json``, :mod:`.modelio`) and
    its weights; nothing is unpickled. Statistics come from ``vecnormalize.json``. An older run,
    with only ``vecnormalize.pkl`` or a zip without a record, needs ``trust_pickle=True`` (a pickle
    can run code; a warning is issued). An RLlib run loads through :func:`.rllib_backend.load_rllib_run`.
    """
    d = Path(run_dir)
    meta = read_meta(d / "train_meta.json")
    meta.setdefault("name", d.name)
    if meta.get("backend") == "rllib":  # an RLlib checkpoint (the ray extra): same predict-style policy
        return load_rllib_run(d, best, trust_pickle=trust_pickle, meta=meta)
    zp = d / ("best_model.zip" if best else "model.zip")
    record = read_sidecar(zp) if zp.exists() else None
    return _load(
        zp,
        d / "vecnormalize.json",
        d / "vecnormalize.pkl",
        meta,
        record,
        str(d / "train_meta.json"),
        trust_pickle,
        str(sidecar_path(zp)),
    )


def ship(
    run_dir: str,
    name: str,
    *,
    best: bool = False,
    extra: Optional[dict] = None,
    dest: Optional[str] = None,
    evaluate_episodes: int = 0,
    trust_pickle: bool = False,
) -> Path:
    """Copy a training run into the agent store as ``name`` (model, statistics as JSON, metadata with the model record).

    ``name`` must be a plain name (:func:`check_name`). The run is loaded first, the safe way
    (its metadata validated, the model rebuilt from its record), so that nothing broken is shipped;
    a run without a model record (older) needs ``trust_pickle`` (SB3's load, with a warning), and
    then ships with a record made from the loaded model. Every file is written atomically.
    ``evaluate_episodes > 0``: also evaluate it on the default suite's fields of its dimension on
    held-out seeds (:func:`heldout_eval`) and store the results as ``eval_heldout``.
    """
    check_name(name)
    d = Path(run_dir)
    out = check_writable(Path(dest) if dest else agents_dir(), "agent store")
    meta = read_meta(d / "train_meta.json")
    if meta.get("backend") == "rllib":
        return _ship_rllib(d, name, meta, out, best, extra, evaluate_episodes)
    model = d / ("best_model.zip" if best else "model.zip")
    if not model.exists():
        raise FileNotFoundError(f"no model file {model}")
    stats = find_stats(d / "vecnormalize.json", d / "vecnormalize.pkl", trust_pickle=trust_pickle)
    record = read_sidecar(model)
    if record is None:
        if not trust_pickle:
            raise RecordError(
                f"{model} has no model record ({sidecar_path(model).name}; an older run): loading it "
                "would unpickle its data, which can run code: pass --trust-pickle only for a run you trust"
            )
        record = model_record(load_model_trusted(model, meta["algo"]))
    meta = _env_facts(meta, str(d / "train_meta.json"))
    meta.pop("_obs_size")
    meta.update({"name": name, "model_file": f"{name}.zip", "from_checkpoint": model.name, "model": record})
    meta.update(extra or {})
    what = str(out / f"{name}.json")
    _policy(model, stats, meta, meta.get("model"), what)  # refuses what would not load from the store
    atomic_write_bytes(out / f"{name}.zip", model.read_bytes())
    if stats is not None:
        save_stats(stats, out / f"{name}.vecnormalize.json")
    atomic_write_json(out / f"{name}.json", meta, indent=2)
    if evaluate_episodes > 0:
        pol = _load(out / f"{name}.zip", out / f"{name}.vecnormalize.json", None, meta, meta.get("model"), what)
        meta["eval_heldout"] = heldout_eval(pol, meta["env_id"], episodes=evaluate_episodes)
        atomic_write_json(out / f"{name}.json", meta, indent=2)
    return out / f"{name}.json"


def _ship_rllib(
    d: Path, name: str, meta: dict, out: Path, best: bool, extra: Optional[dict], evaluate_episodes: int
) -> Path:
    """:func:`ship` of an RLlib run: its final (or best) checkpoint's policy module as ``NAME.zip``."""
    ck = d / (BEST_CHECKPOINT if best else FINAL_CHECKPOINT)
    what = str(out / f"{name}.json")
    data = _pack_rllib(ck, what)
    meta = _env_facts(meta, str(d / "train_meta.json"))
    meta.pop("_obs_size")
    meta.update({"name": name, "model_file": f"{name}.zip", "from_checkpoint": ck.name})
    meta.update(extra or {})
    with tempfile.TemporaryDirectory() as t:  # refuses what would not load from the store
        (Path(t) / f"{name}.zip").write_bytes(data)
        pol = _load_rllib_zip(Path(t) / f"{name}.zip", meta, what)
    atomic_write_bytes(out / f"{name}.zip", data)
    atomic_write_json(out / f"{name}.json", meta, indent=2)
    if evaluate_episodes > 0:  # (the policy just loaded from these very bytes)
        meta["eval_heldout"] = heldout_eval(pol, meta["env_id"], episodes=evaluate_episodes)
        atomic_write_json(out / f"{name}.json", meta, indent=2)
    return out / f"{name}.json"


#: the most held-out episodes per field ``--episodes`` may ask for
MAX_SHIP_EPISODES = 10_000


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m radar_avoid_gym.training.agents RUN_DIR NAME``."""
    p = OneLineParser(
        prog="python -m radar_avoid_gym.training.agents",
        description="ship a training run as an agent: its model, statistics and metadata (with a held-out "
        f"evaluation) as NAME.zip, NAME.vecnormalize.json and NAME.json in --dest (default: "
        f"./{DEFAULT_DEST}, a folder under the current directory; load it with "
        "agents.load_agent_from(FOLDER, NAME))",
    )
    p.add_argument("run_dir", help="a radar-avoid train output folder")
    p.add_argument("name", help="the agent's name (letters, digits, '.', '_', '-')")
    p.add_argument("--best", action="store_true", help="ship best_model.zip (EvalCallback's) instead of model.zip")
    p.add_argument(
        "--episodes",
        type=int_in(0, MAX_SHIP_EPISODES),
        default=16,
        help=f"held-out evaluation episodes per field, 0..{MAX_SHIP_EPISODES:,} (0: none; default 16)",
    )
    p.add_argument(
        "--dest",
        default=DEFAULT_DEST,
        help=f"agent store folder (default: ./{DEFAULT_DEST} under the current directory; the package's "
        "own store, where list_agents() looks, only when named here)",
    )
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="accept an old vecnormalize.pkl and a model zip without a model record in the run (both are "
        "unpickled, which can run code, with a warning: only for files you trust)",
    )
    return p


def main(argv: Optional[list] = None) -> int:
    p = build_parser()
    a = p.parse_args(argv)
    if not a.dest.strip():
        p.exit(2, f"{p.prog}: error: --dest must name a folder, got ''\n")
    try:
        print(
            ship(a.run_dir, a.name, best=a.best, dest=a.dest, evaluate_episodes=a.episodes, trust_pickle=a.trust_pickle)
        )
    except (ValueError, OSError) as e:
        p.exit(2, f"{p.prog}: error: {one_line(e)}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
