# RLlib PPO (new API stack) for `radar-avoid train --backend rllib --algo ppo`, keyed by env id.
# Keys: n_envs (envs per env runner), n_timesteps, fcnet_hiddens / fcnet_activation (the
# RLModule's MLP), and any keyword of PPOConfig.training() (lr, gamma, lambda_, clip_param, ...).
# The values mirror hyperparams/ppo.yml (SB3): 16 envs x 256 steps per update, 5 epochs of
# minibatches of 512, lr 3e-4, gamma 0.99, GAE lambda 0.95, clip 0.2, a 64x64 tanh MLP, no KL term.
RadarAvoid2D-v0:
  n_envs: 16
  n_timesteps: !!float 2.5e6
  train_batch_size_per_learner: 4096
  minibatch_size: 512
  num_epochs: 5
  lr: !!float 3e-4
  gamma: 0.99
  lambda_: 0.95
  clip_param: 0.2
  entropy_coeff: 0.0
  use_kl_loss: false
  vf_clip_param: 10.0
  fcnet_hiddens: [64, 64]
  fcnet_activation: tanh

RadarAvoid3D-v0:
  n_envs: 16
  n_timesteps: !!float 2.5e6
  train_batch_size_per_learner: 4096
  minibatch_size: 512
  num_epochs: 5
  lr: !!float 3e-4
  gamma: 0.99
  lambda_: 0.95
  clip_param: 0.2
  entropy_coeff: 0.0
  use_kl_loss: false
  vf_clip_param: 10.0
  fcnet_hiddens: [64, 64]
  fcnet_activation: tanh
