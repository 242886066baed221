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
