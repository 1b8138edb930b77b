# SAC hyperparameters by env id; loads unchanged in RL Zoo and in `bipedenv train` (keys: see
# ppo.yml). Every key other than RL Zoo's goes to stable_baselines3.SAC.
#
# Residual: the actor's mean layer starts at zero (ZeroResidualInit), so tanh(0) = 0 and the
# deterministic policy is exactly the reference. Exploration is state-dependent (gSDE) from a
# small log_std_init -3, and use_sde_at_warmup makes the first learning_starts steps sample that
# policy too: without it SAC acts uniformly at random until learning_starts (a random residual
# of up to residual_scale x each torque limit, not the reference). The critic warms up on those
# steps and 5k more with the actor frozen. lr 3e-4 is RL Zoo's for MuJoCo SAC. TQC
# (sb3-contrib) is not used: nothing measured here shows it would earn the dependency.
default: &default
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_wrapper:
    - gymnasium.wrappers.TimeLimit: {max_episode_steps: 1000}
  callback:
    - bipedenv.callbacks.ZeroResidualInit
    - bipedenv.callbacks.CriticWarmup: {warmup_steps: 10000}
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  use_sde: true
  use_sde_at_warmup: true
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256], activation_fn=nn.ReLU)"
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
# Push recovery (docs/envs.md): rough ground, so the terrain heights ahead are observed too.
BTSLIPWalkerPush-v0: &push
  <<: *default
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true
    terrain_scan_points: 8
BTSLIPWalker5LinkPush-v0: *push
