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
        if not stages:
            raise ValueError("a curriculum needs at least one stage")
        self.stages = [dict(s) for s in stages]
        self.threshold = float(threshold)
        self.stage = 0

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
        if not cfg:
            return None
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

        :raises ValueError: a stage outside this mix's stages.
        """
        stage = int(state.get("stage", 0))
        if not 0 <= stage < len(self.stages):
            raise ValueError(f"FieldMix: saved stage {stage} is not one of this mix's {len(self.stages)} stages")
        self.stage = stage
        self.episodes = int(state.get("episodes", 0))
        self.history = [dict(h) for h in state.get("history") or []]
        self._recent = []

    @classmethod
    def named(cls, name: str, **kw: Any) -> "FieldMix":
        if name not in FIELD_MIXES:
            raise ValueError(f"unknown field mix {name!r}; known: {', '.join(FIELD_MIXES)}")
        return cls(FIELD_MIXES[name], **kw)
