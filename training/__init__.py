"""Training, shipped agents, the shielded policy and the benchmark (``radar-avoid train`` / ``bench``).

Modules (all need the ``train`` extra: stable-baselines3, sb3-contrib, torch):

* :mod:`.shield` -- the paper's basic command modification (eqs. 6-8) as a batched
  function, a Gymnasium action wrapper, an SB3 VecEnv wrapper and a policy wrapper, and the
  memory shield (a margin from returns seen before and no longer in the cone);
* :mod:`.envs` -- building training / evaluation VecEnvs (native batched env through
  the SB3 adapter when available, else ``DummyVecEnv`` over ``gym.make``), frame stacking,
  VecNormalize, the curriculum wrapper;
* :mod:`.curriculum` -- field difficulty stages stepped up by the evaluation success rate, and
  :class:`~.curriculum.FieldMix`, a distribution of field kinds hardened by the success rate;
* :mod:`.train` -- ``radar-avoid train`` (``main(argv)``) and :func:`~.train.train`;
* :mod:`.agents` -- :func:`~.agents.list_agents`, :func:`~.agents.load_agent`;
* :mod:`.bench` -- ``radar-avoid bench`` (``main(argv)``), on the evaluation harness
  :func:`radar_avoid_gym.evaluation.evaluate` (batched on the native vector env).
"""
