# rl-zoo3 hyperparameters for sb3-selfplay (MLP policies, PPO). GENERATED from sb3_selfplay/presets.py:
#   python -m sb3_selfplay.presets zoo_configs
# Train:
#   python -m rl_zoo3.train --algo ppo --env sb3_selfplay/SumoAnts-v0 \
#       --gym-packages sb3_selfplay --conf-file zoo_configs/ppo.yml
# SelfPlayCallback snapshots every rollout into <log folder>/snapshots (each run and each
# -optimize trial its own) and points the envs at that store. Symmetric games
# train with seat "random" so each snapshot can play either seat (rl-zoo3 trains one model, so
# Run to Goal and Sumo Ants play both seats here; `sb3-selfplay train` trains one policy per
# seat, the preset's `seats: separate`). An asymmetric id trains one role; its snapshots
# never play the other role, so it faces the initial opponent unless opponent_dir names a
# store of the other role (`sb3-selfplay train` trains both roles).
# docs/hyperparameters.md compares every value with the paper's.

sb3_selfplay/SumoAnts-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0, epsilon=0.01)"
  env_kwargs:
    delta: 0.0
    seat: random
    gap_cost_weight: 1.0
    push_reward_weight: 3.0
    reset_noise_floor: 1.0
    healthy_reward: 4.0
    seat_symmetric_observation: True
    fixed_opponents: {"zero": 0.25}
  n_steps: 2048
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.999
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 2000000
        snapshot_every: 1
        curriculum_delay_timesteps: 1000000
        alpha_start: 0.5
        alpha_end: 0.5
        opponent_mass_start: 0.25
        fixed_opponents_start: {"zero": 1.0}
        fixed_opponents_end: {"zero": 0.25}
        fixed_opponents_timesteps: 1000000
        fixed_opponents_delay_timesteps: 1000000

sb3_selfplay/SumoHumans-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
    seat: random
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 3000000
        snapshot_every: 1

sb3_selfplay/RunToGoalAnts-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.0
    seat: random
    healthy_reward: 4.0
  n_steps: 4096
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.03
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 3000000
        snapshot_every: 1
        alpha_end: 0.2

sb3_selfplay/RunToGoalHumans-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
    seat: random
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 3000000
        snapshot_every: 1

sb3_selfplay/YouShallNotPassRunner-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 3000000
        snapshot_every: 1

sb3_selfplay/YouShallNotPassBlocker-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 3000000
        curriculum_timesteps: 3000000
        snapshot_every: 1

sb3_selfplay/KickAndDefendKicker-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 6000000
        curriculum_timesteps: 6000000
        snapshot_every: 1

sb3_selfplay/KickAndDefendKeeper-v0:
  n_envs: 4
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 1024
  batch_size: 512
  n_epochs: 6
  learning_rate: !!float 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_timesteps: 6000000
        curriculum_timesteps: 6000000
        snapshot_every: 1
