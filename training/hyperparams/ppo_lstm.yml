# rl-zoo3 format: `--algo ppo_lstm` is sb3-contrib's RecurrentPPO (`radar-avoid train --algo recurrent-ppo`).
RadarAvoid2D-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, enable_critic_lstm=False, shared_lstm=True, log_std_init=-0.5)"

RadarAvoid3D-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, enable_critic_lstm=False, shared_lstm=True, log_std_init=-0.5)"
