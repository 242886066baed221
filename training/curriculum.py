"""A curriculum over field difficulty driven by the evaluation success rate.

Stages are generator options (``{"density": 0.005}``, ...). Training starts at stage 0;
after every evaluation (EvalCallback) whose success rate reaches ``threshold``, both the
training and the evaluation envs move to the next stage (through
:class:`~.envs.CurriculumWrapper`). The stage history is kept for the metadata.

:class:`FieldMix` and :data:`FIELD_MIXES` (a curriculum over field kinds) live in :mod:`.fieldmix`
and are re-exported here.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from .envs import set_field_options
from .fieldmix import FIELD_MIXES, FieldMix  # noqa: F401  (re-exported: the curriculum over field kinds)


class Curriculum:
    """Ordered difficulty stages and the success threshold that advances them."""

    def __init__(self, stages: Sequence[dict], threshold: float = 0.7) -> None:
        if isinstance(stages, (str, bytes, dict)) or not isinstance(stages, Sequence) or not stages:
            raise ValueError(
                f"a curriculum needs a non-empty list of stages (dicts of field options), got {stages!r:.80}"
            )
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
            raise ValueError(
                f"curriculum stage must be an integer in [0, {len(self.stages) - 1}] (this run's "
                f"{len(self.stages)} stages), got {stage!r:.80}"
            )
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


def resolve_curriculum(
    env_id: str, extras: dict, env_kwargs: dict, curriculum: Optional[bool]
) -> tuple[Optional[dict], Optional[Curriculum]]:
    """The curriculum of a run, for every backend: ``(config, Curriculum)``, or ``(None, None)`` without one.

    :param extras: the env's training extras (``hyperparams/radar_avoid.yml``), whose ``curriculum``
        is ``{stages: [...], threshold: x}``.
    :param curriculum: True, False, or None: on when the extras define one and ``env_kwargs`` sets
        neither ``field``, ``field_mix`` nor an option the stages set.
    :raises ValueError: ``curriculum`` True with an option the stages set in ``env_kwargs``, or for an
        env without a curriculum.
    """
    cfg = extras.get("curriculum")
    staged = sorted({k for st in (cfg or {}).get("stages", []) for k in st} & set(env_kwargs))
    if curriculum is None:
        curriculum = bool(cfg) and "field" not in env_kwargs and "field_mix" not in env_kwargs and not staged
    elif curriculum and staged:
        raise ValueError(
            f"--curriculum sets {', '.join(staged)} at every stage: drop it from --env-kwargs, "
            "or train without the curriculum (--no-curriculum)"
        )
    cur = Curriculum.from_config(cfg) if curriculum else None
    if curriculum and cur is None:
        raise ValueError(f"no curriculum defined for {env_id} in radar_avoid.yml")
    return (cfg if cur is not None else None), cur


def curriculum_entry(curriculum: Curriculum, timesteps: int, success_rate: float) -> dict[str, Any]:
    """Step ``curriculum`` on an evaluation's success rate; the history entry of that evaluation."""
    advanced = curriculum.update(success_rate)
    return {
        "timesteps": int(timesteps),
        "success_rate": float(success_rate),
        "stage": curriculum.stage,
        "advanced": advanced,
    }


def curriculum_meta(curriculum: Optional[Curriculum], history: list) -> Optional[dict]:
    """``train_meta.json``'s ``curriculum`` (stage, options, stages, threshold, history); None without one."""
    if curriculum is None:
        return None
    return dict(curriculum_state(curriculum, history) or {}, stages=curriculum.stages, threshold=curriculum.threshold)


def curriculum_state(curriculum: Optional[Curriculum], history: list) -> Optional[dict]:
    """The checkpoint record's ``curriculum`` (stage, options, history); None without one."""
    if curriculum is None:
        return None
    return {"stage": curriculum.stage, "options": curriculum.options, "history": history}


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
        entry = curriculum_entry(self.curriculum, self.num_timesteps, rate)
        self.history.append(entry)
        self.logger.record("curriculum/stage", self.curriculum.stage)
        if entry["advanced"]:
            self.apply()
            if self.verbose:
                print(f"curriculum: success {rate:.2f} -> stage {self.curriculum.stage} {self.curriculum.options}")
        return True
