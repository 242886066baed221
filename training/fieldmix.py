"""A distribution of field kinds that hardens with the success rate (``env_kwargs["field_mix"]``).

:class:`FieldMix` draws each episode's field from the current stage of a named mix
(:data:`FIELD_MIXES`) and moves to the next stage when the success rate of the last finished
episodes reaches its threshold. The envs of :mod:`.envs` record the episodes; :mod:`.curriculum`
re-exports both names (the curriculum over field density lives there).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


#: named field distributions for :class:`FieldMix` (``env_kwargs["field_mix"]``): stages of field specs
#: (a generator name under ``field`` and its options), easiest first
FIELD_MIXES: dict[str, list[list[dict]]] = {
    "suite2d": [
        [{"field": "forest", "density": 0.01}, {"field": "forest", "density": 0.02}],
        [
            {"field": "forest", "density": 0.02},
            {"field": "forest", "density": 0.04},
            {"field": "urban"},
            {"field": "wall", "n_gaps": 2},
        ],
        [
            {"field": "forest", "density": 0.04},
            {"field": "forest", "density": 0.06},
            {"field": "forest", "density": 0.08},
            {"field": "urban"},
            {"field": "wall"},
            {"field": "wall", "n_gaps": 2},
        ],
    ],
    "wall2d": [
        [{"field": "wall", "wall_length": 20.0}, {"field": "wall", "n_gaps": 2}],
        [
            {"field": "wall", "wall_length": 35.0},
            {"field": "wall", "wall_length": 30.0, "wall_shift": 10.0},
            {"field": "wall", "n_gaps": 1},
        ],
        [
            {"field": "wall", "wall_length": 50.0},
            {"field": "wall", "wall_length": 50.0, "wall_shift": 15.0},
            {"field": "wall", "n_gaps": 1},
        ],
        [{"field": "wall"}, {"field": "wall", "wall_length": 60.0, "wall_shift": 20.0}, {"field": "wall", "n_gaps": 1}],
    ],
    "moving2d": [  # moving obstacles (crossing flows, random walkers) among static ones
        [
            {"field": "crossing", "speed": [0.5, 1.0]},
            {"field": "forest", "density": 0.01, "moving": 8},
            {"field": "forest", "density": 0.02},
        ],
        [
            {"field": "crossing", "speed": [0.5, 2.5]},
            {"field": "crossing", "speed": [1.5, 2.5], "count": 16},
            {"field": "forest", "density": 0.02, "moving": 16},
            {"field": "forest", "density": 0.04, "moving": 8},
            {"field": "forest", "density": 0.04},
            {"field": "urban"},
        ],
    ],
    # every family of the default suite but urban, which it holds out (a test of generalisation): forests
    # up to the dense one, walls, crossing flows and random walkers; the last stage keeps the easy fields
    "allround2d": [
        [
            {"field": "forest", "density": 0.01},
            {"field": "forest", "density": 0.02},
            {"field": "crossing", "speed": [0.5, 1.0]},
            {"field": "wall", "wall_length": 20.0},
        ],
        [
            {"field": "forest", "density": 0.02, "moving": 8},
            {"field": "forest", "density": 0.04},
            {"field": "crossing", "speed": [0.5, 2.5]},
            {"field": "wall", "wall_length": 35.0},
            {"field": "wall", "n_gaps": 2},
        ],
        [
            {"field": "forest", "density": 0.01},
            {"field": "forest", "density": 0.02, "moving": 16},
            {"field": "forest", "density": 0.04},
            {"field": "forest", "density": 0.06},
            {"field": "forest", "density": 0.08},
            {"field": "crossing", "speed": [0.5, 2.5]},
            {"field": "crossing", "speed": [1.5, 2.5], "count": 16},
            {"field": "wall", "wall_length": 50.0, "wall_shift": 15.0},
            {"field": "wall", "n_gaps": 1},
            {"field": "wall"},
        ],
    ],
    "suite3d": [
        [{"field": "mixed", "density": 0.5}, {"field": "mixed", "density": 1.0}, {"field": "village"}],
        [
            {"field": "mixed", "density": 1.0},
            {"field": "mixed", "density": 2.0},
            {"field": "village"},
            {"field": "urban"},
            {"field": "forest", "density": 0.02},
        ],
    ],
    # every 3D family of the default suite but the village, which it holds out
    "allround3d": [
        [
            {"field": "mixed", "density": 0.5},
            {"field": "mixed", "density": 1.0},
            {"field": "crossing", "speed": [0.5, 1.0]},
        ],
        [
            {"field": "mixed", "density": 0.5},
            {"field": "mixed", "density": 1.0},
            {"field": "mixed", "density": 2.0},
            {"field": "urban"},
            {"field": "forest", "density": 0.01, "moving": 16},
            {"field": "forest", "density": 0.02},
            {"field": "crossing", "speed": [0.5, 2.5]},
            {"field": "crossing", "speed": [1.5, 2.5], "count": 16},
        ],
    ],
}


# allround2d with urban blocks in its last two stages (every family of the default suite) and one
# more fast crossing flow in the last
FIELD_MIXES["allround2d-urban"] = [
    FIELD_MIXES["allround2d"][0],
    [*FIELD_MIXES["allround2d"][1], {"field": "urban"}],
    [*FIELD_MIXES["allround2d"][2], {"field": "urban"}, {"field": "crossing", "speed": [1.5, 2.5]}],
]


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
        self._recent = self._recent[-self.window :]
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
