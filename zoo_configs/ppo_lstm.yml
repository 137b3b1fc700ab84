# rl-zoo3 hyperparameters for sb3-selfplay (LSTM policies, sb3-contrib RecurrentPPO).
#   python -m rl_zoo3.train --algo ppo_lstm --env sb3_selfplay/SumoAnts-v0 \
#       --gym-packages sb3_selfplay --conf-file zoo_configs/ppo_lstm.yml
# The paper (Bansal et al. 2018): Adam lr 1e-3, clip 0.2, gamma 0.995, GAE lambda 0.95,
# 3 epochs per iteration, alpha annealed to 0 over 500 iterations (1000 for Kick and
# Defend). Batches here are sized for one machine, not the paper's 409600 samples per iteration.
# SelfPlayCallback snapshots every rollout into <log folder>/snapshots (each run and each
# -optimize trial its own) and points the envs at it.

sb3_selfplay/SumoAnts-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpLstmPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.0
  n_steps: 256
  batch_size: 1024
  n_epochs: 3
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # the paper's LSTM: 128-unit ReLU input layer, 128-unit LSTM, linear output; separate for
  # actor and critic
  policy_kwargs: "__import__('sb3_selfplay.policies', fromlist=['lstm_policy_kwargs']).lstm_policy_kwargs()"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/SumoHumans-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpLstmPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 256
  batch_size: 1024
  n_epochs: 3
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # the paper's LSTM: 128-unit ReLU input layer, 128-unit LSTM, linear output; separate for
  # actor and critic
  policy_kwargs: "__import__('sb3_selfplay.policies', fromlist=['lstm_policy_kwargs']).lstm_policy_kwargs()"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 500

sb3_selfplay/KickAndDefendKicker-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpLstmPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 256
  batch_size: 1024
  n_epochs: 3
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # the paper's LSTM: 128-unit ReLU input layer, 128-unit LSTM, linear output; separate for
  # actor and critic
  policy_kwargs: "__import__('sb3_selfplay.policies', fromlist=['lstm_policy_kwargs']).lstm_policy_kwargs()"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 1000

sb3_selfplay/KickAndDefendKeeper-v0:
  n_envs: 8
  n_timesteps: !!float 2e7
  policy: 'MlpLstmPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  env_kwargs:
    delta: 0.5
  n_steps: 256
  batch_size: 1024
  n_epochs: 3
  learning_rate: !!float 3e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # the paper's LSTM: 128-unit ReLU input layer, 128-unit LSTM, linear output; separate for
  # actor and critic
  policy_kwargs: "__import__('sb3_selfplay.policies', fromlist=['lstm_policy_kwargs']).lstm_policy_kwargs()"
  callback:
    - sb3_selfplay.callbacks.SelfPlayCallback:
        anneal_rollouts: 1000
