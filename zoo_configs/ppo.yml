# rl-zoo3 hyperparameters for sb3-selfplay (MLP policies, PPO).
#   python -m rl_zoo3.train --algo ppo --env sb3_selfplay/SumoAnts-v0 \
#       --gym-packages sb3_selfplay --conf-file zoo_configs/ppo.yml
# The paper (Bansal et al. 2018): Adam lr 1e-3, clip 0.2, gamma 0.995, GAE lambda 0.95,
# 6 epochs per iteration, alpha annealed to 0 over 500 iterations (1000 for Kick and
# Defend). Batches here are sized for one machine, not the paper's 409600 samples per iteration.
# SelfPlayCallback snapshots every rollout into <log folder>/snapshots (each run and each
# -optimize trial its own) and points the envs at it.

sb3_selfplay/SumoAnts-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.0
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/SumoHumans-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/RunToGoalAnts-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.0
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/RunToGoalHumans-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/YouShallNotPassRunner-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/YouShallNotPassBlocker-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/KickAndDefendKicker-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 1000

sb3_selfplay/KickAndDefendKeeper-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 2048
  batch_size: 1024
  n_epochs: 6
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh)"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 1000
