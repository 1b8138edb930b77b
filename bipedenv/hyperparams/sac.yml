# SAC hyperparameters by env id, in the RL Baselines3 Zoo layout (keys: see ppo.yml). Keys other
# than n_timesteps, policy, n_envs, normalize, policy_kwargs, env_kwargs and max_episode_steps go
# to stable_baselines3.SAC as keyword arguments.
#
# Residual: the actor's mean layer starts at zero, so tanh(0) = 0 and the deterministic policy
# is exactly the reference. learning_starts is kept short because SAC acts uniformly at random
# until then (a random residual, not the reference).
default: &default
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  max_episode_steps: 1000
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: relu
    log_std_init: -2.0
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true  # as in ppo.yml: the torque baseline observes the FSM phases too

BTSLIPWalker-v0: *default
BTSLIPWalker7Link-v0: *default
BTSLIPWalker5Link-v0: *default
BTSLIPWalkerThesis-v0: *default
BTSLIPWalker5LinkThesis-v0: *default
BTSLIPWalkerRough-v0:
  <<: *default
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true  # as in ppo.yml: the torque baseline observes the FSM phases too
    terrain_scan_points: 8
