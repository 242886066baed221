# Training extras that rl-zoo3's hyperparameter files cannot hold (keyed by env id):
#   env_kwargs: kwargs of gymnasium.make for the *training* envs (evaluation on the default suite uses none)
#   curriculum: stages of field generator options, advanced when the EvalCallback success rate >= threshold
#   eval_freq / eval_episodes / checkpoint_freq: in environment steps (summed over envs)
RadarAvoid2D-v0:
  env_kwargs: {jitter: 5.0}
  curriculum:
    threshold: 0.6
    stages: [{density: 0.003}, {density: 0.006}, {density: 0.01}, {density: 0.015}, {density: 0.02}, {density: 0.03}, {density: 0.04}]
  eval_freq: 20000
  eval_episodes: 10
  checkpoint_freq: 50000

RadarAvoid3D-v0:
  env_kwargs: {}
  curriculum:
    threshold: 0.6
    stages: [{density: 0.25}, {density: 0.5}, {density: 0.75}, {density: 1.0}, {density: 1.5}]
  eval_freq: 20000
  eval_episodes: 10
  checkpoint_freq: 50000
