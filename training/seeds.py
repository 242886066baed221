"""The seed ranges of the training package: one source for every command.

Each use draws from its own range, so that no policy is ever judged on an episode it
trained on or was selected on:

* training envs: ``seed + i`` with the training seed ``seed`` in ``0..MAX_TRAIN_SEED``
  (``radar-avoid train``; the project's runs use seeds below 1000);
* evaluation during training (``EvalCallback``, the curriculum, the RLlib backend):
  ``EVAL_SEED_OFFSET + seed + i``, from 1,000,000;
* the held-out evaluation stored in a shipped agent's metadata and the sweeps' final
  evaluation: ``HELDOUT_SEED_BASE + i``, from 1,500,000;
* the bench (and the ablation's evaluation): ``BENCH_SEED_BASE + i``, from 2,000,000.
"""

from __future__ import annotations

#: first seed of the evaluation during training (``EVAL_SEED_OFFSET + seed + i``)
EVAL_SEED_OFFSET = 1_000_000
#: first seed of the held-out evaluation of shipped agents and of sweep trials
HELDOUT_SEED_BASE = 1_500_000
#: first seed of the bench's episodes
BENCH_SEED_BASE = 2_000_000
#: the largest training seed: its evaluation seeds ``EVAL_SEED_OFFSET + seed + i`` stay below 2**32
MAX_TRAIN_SEED = 2**31 - 1
#: the largest seed numpy's and SB3's generators take (a seed recorded in a run's metadata)
MAX_NUMPY_SEED = 2**32 - 1
