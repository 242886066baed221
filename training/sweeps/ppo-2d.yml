# An example sweep: `radar-avoid sweep ppo-2d.yml --ray local` (or --ray HOST:PORT on a cluster).
# Four PPO trials on the 2D forest: two seeds x two training densities, a random learning rate
# each; every trial evaluated on the bench's forest fields on held-out seeds.
name: ppo-2d-density
storage: out/sweeps
num_samples: 1
cpus_per_trial: 1
search_seed: 0
metric: heldout_success
train:
  backend: sb3
  algo: ppo
  env_id: RadarAvoid2D-v0
  timesteps: 200000
  n_envs: 16
  curriculum: false
  eval_freq: 50000
  eval_episodes: 16
search:
  seed: {grid: [0, 1]}
  env_kwargs.density: {grid: [0.02, 0.04]}
  hyperparams.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
heldout:
  suite: default
  fields: [forest-0.02, forest-0.04, forest-0.06]
  episodes: 16
