# PPO hyperparameters by env id. The file loads unchanged in RL Baselines3 Zoo
#   python -m rl_zoo3.train --algo ppo --env BTSLIPWalker-v0 --gym-packages bipedenv -conf ppo.yml
# and in `bipedenv train`, so it holds RL Zoo's keys only:
#   n_timesteps    training budget (the CLI's --timesteps overrides it)
#   policy         SB3 policy name
#   n_envs         parallel envs (bipedenv: in-process by default, --vec-env; --n-envs overrides)
#   normalize      VecNormalize kwargs (true: defaults; false: off); gamma is added as in the Zoo
#   policy_kwargs  a Python expression string, as in the Zoo (bipedenv reads it without eval:
#                  literals, lists, dict(...), nn.<Activation>)
#   env_kwargs     passed to gymnasium.make: action mode, residual scale and cost, ...
#   env_wrapper    gymnasium.wrappers.TimeLimit sets the training episode length in env steps
#                  (bipedenv passes it to gymnasium.make; `--set max_episode_steps=N` too)
#   callback       the residual recipe, bipedenv.callbacks.* (run by the Zoo and by bipedenv):
#                  ZeroResidualInit  the actor's last layer starts at zero, so the untrained
#                                    policy is exactly the reference (Silver et al. 2018)
#                  CriticWarmup      the actor is frozen for the first warmup_steps env steps
#                                    (10 rollouts) while the critic learns the reference's values
#                  ResidualScaleRamp optional: {start: 0.25, steps: 200000} grows the residual
#                                    scale from a quarter to full (not used by default)
# Every other key goes to stable_baselines3.PPO; learning_rate accepts "lin_<value>".
#
# The recipe of the residual-RL trial (issue 14, SPEC section 7): 8 envs x n_steps 256, one
# torch thread, log_std_init -2 (std 0.14 x residual_scale of a torque limit: small exploration
# around the controller; SB3's 0 adds +-0.2 of a torque limit of noise to every step), learning
# rate 1e-4; batch size and epochs are SB3's defaults. The same settings train the torque-mode
# baseline (--mode torque; its last layer is not zeroed and the warm-up is harmless) so the
# comparison differs only in the action mode; reference_in_loop: true keeps the reference's FSM
# phases in that baseline's observation too (torque mode leaves the reference out by default).
# docs/results.md section 3 was trained with the previous recipe (2 envs, n_steps 1024, batch
# 256, 5 epochs, lr 3e-4, log_std_init -1, no warm-up).
default: &default
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_wrapper:
    - gymnasium.wrappers.TimeLimit: {max_episode_steps: 1000}
  callback:
    - bipedenv.callbacks.ZeroResidualInit
    - bipedenv.callbacks.CriticWarmup: {warmup_steps: 20480}
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  learning_rate: 1.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"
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
# Push recovery (docs/envs.md): rough ground, so the terrain heights ahead are observed too.
BTSLIPWalker5LinkPush-v0:
  <<: *default
  env_kwargs:
    action_mode: residual
    residual_scale: 0.2
    residual_cost_weight: 0.1
    reference_in_loop: true
    terrain_scan_points: 8
# The 7-link needs more authority (0.5 of each torque limit per unit action), a bounded
# speed-tracking forward reward at the reference's 0.8 m/s (paid per m/s, the policy sped up and
# fell more) and a learning rate decaying linearly to 0 over the budget (at a constant 1e-4 the
# policy drifted instead of settling): docs/results.md section 4.
BTSLIPWalkerPush-v0:
  <<: *default
  learning_rate: lin_1e-4
  env_kwargs:
    action_mode: residual
    residual_scale: 0.5
    residual_cost_weight: 0.1
    reference_in_loop: true
    terrain_scan_points: 8
    target_speed: 0.8
