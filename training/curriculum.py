"""A curriculum over field difficulty driven by the evaluation success rate.

Stages are generator options (``{"density": 0.005}``, ...). Training starts at stage 0;
after every evaluation (EvalCallback) whose success rate reaches ``threshold``, both the
training and the evaluation envs move to the next stage (through
:class:`~.envs.CurriculumWrapper`). The stage history is kept for the metadata.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from .envs import set_field_options


class Curriculum:
    """Ordered difficulty stages and the success threshold that advances them."""

    def __init__(self, stages: Sequence[dict], threshold: float = 0.7) -> None:
        if isinstance(stages, (str, bytes, dict)) or not isinstance(stages, Sequence) or not stages:
            raise ValueError(f"a curriculum needs a non-empty list of stages (dicts of field options), got {stages!r:.80}")
        for st in stages:
            if not isinstance(st, dict) or not all(isinstance(k, str) for k in st):
                raise ValueError(f"a curriculum stage must be a dict of field options, got {st!r:.80}")
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not 0.0 < float(threshold) <= 1.0:
            raise ValueError(f"curriculum threshold must be a number in (0, 1], got {threshold!r:.80}")
        self.stages = [dict(s) for s in stages]
        self.threshold = float(threshold)
        self.stage = 0

    def restore(self, state: Any) -> None:
        """Continue at a saved stage (``{"stage": i, ...}`` of a checkpoint record, a resumed run).

        :raises ValueError: ``state`` is not a dict, or its stage is not an integer in
            ``[0, len(stages) - 1]`` (a stage of another curriculum is never clamped or wrapped).
        """
        if not isinstance(state, dict):
            raise ValueError(f"curriculum state must be a dict with a 'stage', got {state!r:.80}")
        stage = state.get("stage")
        if isinstance(stage, bool) or not isinstance(stage, int) or not 0 <= stage < len(self.stages):
            raise ValueError(f"curriculum stage must be an integer in [0, {len(self.stages) - 1}] (this run's "
                             f"{len(self.stages)} stages), got {stage!r:.80}")
        self.stage = stage

    @property
    def options(self) -> dict:
        return self.stages[self.stage]

    @property
    def done(self) -> bool:
        return self.stage >= len(self.stages) - 1

    def update(self, success_rate: float) -> bool:
        """Advance one stage when ``success_rate >= threshold``; True if it advanced."""
        if success_rate >= self.threshold and not self.done:
            self.stage += 1
            return True
        return False

    @classmethod
    def from_config(cls, cfg: Optional[dict]) -> Optional["Curriculum"]:
        """The curriculum of ``{"stages": [...], "threshold": x}`` (None for an empty config).

        :raises ValueError: not a dict, no stages, an unknown key, a bad stage or threshold.
        """
        if not cfg:
            return None
        if not isinstance(cfg, dict) or "stages" not in cfg or set(cfg) - {"stages", "threshold"}:
            raise ValueError(f"a curriculum config is {{stages: [...], threshold: x}}, got {cfg!r:.80}")
        return cls(cfg["stages"], cfg.get("threshold", 0.7))


class CurriculumCallback(BaseCallback):
    """``callback_after_eval`` of an EvalCallback: steps the curriculum up on high success."""

    def __init__(self, curriculum: Curriculum, train_env, eval_env, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.curriculum = curriculum
        self.train_env = train_env
        self.eval_env = eval_env
        self.history: list[dict[str, Any]] = []
        self.apply()

    def apply(self) -> None:
        set_field_options(self.train_env, **self.curriculum.options)
        set_field_options(self.eval_env, **self.curriculum.options)

    def _on_step(self) -> bool:
        parent = self.parent
        buf = getattr(parent, "_is_success_buffer", [])
        rate = float(np.mean(buf)) if len(buf) else 0.0
        advanced = self.curriculum.update(rate)
        self.history.append(
            {"timesteps": int(self.num_timesteps), "success_rate": rate, "stage": self.curriculum.stage, "advanced": advanced}
        )
        self.logger.record("curriculum/stage", self.curriculum.stage)
        if advanced:
            self.apply()
            if self.verbose:
                print(f"curriculum: success {rate:.2f} -> stage {self.curriculum.stage} {self.curriculum.options}")
        return True


#: named field distributions for :class:`FieldMix` (``env_kwargs["field_mix"]``): stages of field specs
#: (a generator name under ``field`` and its options), easiest first
FIELD_MIXES: dict[str, list[list[dict]]] = {
    "suite2d": [
        [{"field": "forest", "density": 0.01}, {"field": "forest", "density": 0.02}],
        [{"field": "forest", "density": 0.02}, {"field": "forest", "density": 0.04}, {"field": "urban"},
         {"field": "wall", "n_gaps": 2}],
        [{"field": "forest", "density": 0.04}, {"field": "forest", "density": 0.06},
         {"field": "forest", "density": 0.08}, {"field": "urban"}, {"field": "wall"}, {"field": "wall", "n_gaps": 2}],
    ],
    "wall2d": [
        [{"field": "wall", "wall_length": 20.0}, {"field": "wall", "n_gaps": 2}],
        [{"field": "wall", "wall_length": 35.0}, {"field": "wall", "wall_length": 30.0, "wall_shift": 10.0},
         {"field": "wall", "n_gaps": 1}],
        [{"field": "wall", "wall_length": 50.0}, {"field": "wall", "wall_length": 50.0, "wall_shift": 15.0},
         {"field": "wall", "n_gaps": 1}],
        [{"field": "wall"}, {"field": "wall", "wall_length": 60.0, "wall_shift": 20.0}, {"field": "wall", "n_gaps": 1}],
    ],
    "suite3d": [
        [{"field": "mixed", "density": 0.5}, {"field": "mixed", "density": 1.0}, {"field": "village"}],
        [{"field": "mixed", "density": 1.0}, {"field": "mixed", "density": 2.0}, {"field": "village"},
         {"field": "urban"}, {"field": "forest", "density": 0.02}],
    ],
}


class FieldMix:
    """A distribution of fields that hardens with the success rate (a curriculum over field kinds).

    Each episode draws one spec of the current stage uniformly (with the env's seeded generator);
    every finished episode is recorded, and when the success rate over the last ``window``
    episodes reaches ``threshold`` the mix moves to the next stage (the window restarts). One
    instance may serve several envs of one process (a DummyVecEnv): they then share the stage.

    :param stages: lists of field specs, ``{"field": name, **generator options}``.
    :raises ValueError: no stage, an empty stage, a spec without ``field``, a bad threshold/window.
    """

    def __init__(self, stages: Sequence[Sequence[dict]], threshold: float = 0.6, window: int = 50) -> None:
        if not stages or any(not st for st in stages):
            raise ValueError("FieldMix: stages must be a non-empty list of non-empty lists of field specs")
        for st in stages:
            for spec in st:
                if not isinstance(spec, dict) or not isinstance(spec.get("field"), str):
                    raise ValueError(f"FieldMix: each spec needs a generator name under 'field', got {spec!r}")
        if not 0.0 < float(threshold) <= 1.0:
            raise ValueError(f"FieldMix: threshold must be in (0, 1], got {threshold!r}")
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"FieldMix: window must be a positive integer, got {window!r}")
        self.stages = [[dict(s) for s in st] for st in stages]
        self.threshold = float(threshold)
        self.window = int(window)
        self.stage = 0
        self._recent: list[bool] = []
        self.history: list[dict[str, Any]] = []
        self.episodes = 0

    def sample(self, rng: np.random.Generator) -> dict:
        """A field spec of the current stage (a copy)."""
        st = self.stages[self.stage]
        return dict(st[int(rng.integers(len(st)))])

    def record(self, success: bool) -> bool:
        """Count a finished episode; True when the stage advanced."""
        self.episodes += 1
        self._recent.append(bool(success))
        self._recent = self._recent[-self.window:]
        rate = float(np.mean(self._recent))
        if len(self._recent) >= self.window and rate >= self.threshold and self.stage < len(self.stages) - 1:
            self.stage += 1
            self._recent = []
            self.history.append({"episodes": self.episodes, "success_rate": rate, "stage": self.stage})
            return True
        return False

    def restore(self, state: dict) -> None:
        """Continue from a saved :func:`~.envs.field_mix_state` (a resumed run): stage, episodes, history.

        :raises ValueError: not a dict, a stage outside this mix's stages, a bad episode count or history.
        """
        if not isinstance(state, dict):
            raise ValueError(f"FieldMix: saved state must be a dict, got {state!r:.80}")
        stage, episodes, history = state.get("stage", 0), state.get("episodes", 0), state.get("history") or []
        if isinstance(stage, bool) or not isinstance(stage, int) or not 0 <= stage < len(self.stages):
            raise ValueError(f"FieldMix: saved stage {stage!r:.80} is not one of this mix's {len(self.stages)} stages")
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
            raise ValueError(f"FieldMix: saved episodes must be an integer >= 0, got {episodes!r:.80}")
        if not isinstance(history, list) or not all(isinstance(h, dict) for h in history):
            raise ValueError(f"FieldMix: saved history must be a list of dicts, got {history!r:.80}")
        self.stage = stage
        self.episodes = episodes
        self.history = [dict(h) for h in history]
        self._recent = []

    @classmethod
    def named(cls, name: str, **kw: Any) -> "FieldMix":
        if name not in FIELD_MIXES:
            raise ValueError(f"unknown field mix {name!r}; known: {', '.join(FIELD_MIXES)}")
        return cls(FIELD_MIXES[name], **kw)
