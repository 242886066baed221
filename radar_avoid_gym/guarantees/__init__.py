"""Guarantee conditions for the reactive laws, and a falsification search that attacks them.

* :mod:`.envelope` -- each law's sufficient condition for collision-free flight, as a predicate
  on the env config and a ball field (``docs/guarantees.md`` states them with proof sketches);
* :mod:`.fields` -- ball fields (circles / spheres, start, goal) and their route geometry;
* :mod:`.family` -- the parameterised family of fields the search moves through;
* :mod:`.rollout` -- batched episodes on the vector core, and replays through the env;
* :mod:`.search` -- CMA-ES over the family minimising the least clearance, one cell at a time;
* :mod:`.runner`, :mod:`.cli` -- ``radar-avoid guarantees``: the cached search, its table,
  counterexamples and pictures.
"""

from .envelope import CONDITIONS, LAW_CONDITIONS, Verdict, check, condition_for
from .fields import BallBatch, BallField

__all__ = ["CONDITIONS", "LAW_CONDITIONS", "BallBatch", "BallField", "Verdict", "check", "condition_for"]
