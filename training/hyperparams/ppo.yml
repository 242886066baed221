# rl-zoo3 format (keyed by env id). Also read by `radar-avoid train --algo ppo`.
#   python -m rl_zoo3.train --algo ppo --env RadarAvoid2D-v0 --gym-packages radar_avoid_gym \
#       --conf-file radar_avoid_gym.training.hyperparams.ppo   (or the path of this file)
# Keys outside rl-zoo3's vocabulary (field curriculum, training env kwargs) live in radar_avoid.yml.
RadarAvoid2D-v0:
  n_envs: 16
  n_timesteps: !!float 2.5e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"

RadarAvoid3D-v0:
  n_envs: 16
  n_timesteps: !!float 2.5e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"
