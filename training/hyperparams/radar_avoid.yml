# Training extras that rl-zoo3's hyperparameter files cannot hold (keyed by env id):
#   env_kwargs: kwargs of gymnasium.make for the *training* envs (evaluation on the default suite uses none)
#   curriculum: stages of field generator options, advanced when the EvalCallback success rate >= threshold
#   eval_freq / eval_episodes / checkpoint_freq: in environment steps (summed over envs)
RadarAvoid2D-v0:
  env_kwargs: {jitter: 5.0}
  curriculum:
    # up to the bench's dense forest (0.08 trees/m^2, where the best reactive law succeeds <= 10%)
    threshold: 0.5
    stages: [{density: 0.005}, {density: 0.01}, {density: 0.02}, {density: 0.03}, {density: 0.04}, {density: 0.05}, {density: 0.06}, {density: 0.07}, {density: 0.08}]
  eval_freq: 50000
  eval_episodes: 16
  checkpoint_freq: 500000

RadarAvoid3D-v0:
  env_kwargs: {}
  curriculum:
    threshold: 0.5
    stages: [{density: 0.25}, {density: 0.5}, {density: 0.75}, {density: 1.0}, {density: 1.5}, {density: 2.0}]
  eval_freq: 50000
  eval_episodes: 16
  checkpoint_freq: 500000
