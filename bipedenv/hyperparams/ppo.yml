# PPO hyperparameters by env id, in the RL Baselines3 Zoo layout. Keys other than the ones below
# go to stable_baselines3.PPO as keyword arguments.
#   n_timesteps        training budget (the CLI's --timesteps overrides it)
#   policy             SB3 policy name
#   n_envs             parallel envs (SubprocVecEnv when > 1; --n-envs overrides)
#   normalize          VecNormalize kwargs (true: defaults; false: off)
#   policy_kwargs      net_arch, activation_fn ("tanh", "relu", "elu"), log_std_init, ...
#   env_kwargs         passed to gymnasium.make: action mode, residual scale and cost, ...
#   max_episode_steps  training episode length in env steps (the registration's 2000 if absent)
# learning_rate accepts "lin_<value>" for a linear decay to 0, as in the Zoo.
#
# Residual: the actor's last layer starts at zero (bipedenv.training.zero_residual_output), so
# the untrained policy is exactly the reference; log_std_init -1 (std 0.37 x residual_scale of a
# torque limit) explores around it without knocking it over at once. The same settings train
# the torque-mode baseline (--mode torque) so the comparison differs only in the action mode;
# reference_in_loop: true keeps the reference's FSM phases in that baseline's observation too
# (torque mode leaves the reference out by default).
default: &default
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  max_episode_steps: 1000
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true

BTSLIPWalker-v0: *default
BTSLIPWalker7Link-v0: *default
BTSLIPWalker5Link-v0: *default
BTSLIPWalkerThesis-v0: *default
BTSLIPWalker5LinkThesis-v0: *default
BTSLIPWalkerRough-v0:
  <<: *default
  # terrain heights ahead let the policy see what it steps on
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true
    terrain_scan_points: 8
