# Pretrained models shipped with bipedenv: `bipedenv pretrained [--json]` lists them,
# `bipedenv eval --policy pretrained:NAME` evaluates one, and
# `bipedenv.policies.load_pretrained(NAME)` loads one in Python.
# An entry, keyed by its name:
#   env_id:      the env id it was trained on
#   env_kwargs:  its env kwargs (action mode, terrain, pushes, terrain scan, ...)
#   algo:        ppo or sac
#   mode:        the action mode (residual, torque, command)
#   path:        folder, relative to this file, holding model.zip (and vecnormalize.pkl when the
#                run normalised observations)
#   description: one line: what it was trained for, budget and held-out result
# BIPEDENV_PRETRAINED=/path/to/registry.yml uses another registry (its paths relative to it).
models:
  push5-command-ppo:
    env_id: BTSLIPWalker5LinkPush-v0
    env_kwargs:
      action_mode: command
      residual_scale: 0.2
      residual_cost_weight: 0.1
      reference_in_loop: true
      terrain_scan_points: 8
    algo: ppo
    mode: command
    path: push5-command-ppo
    description: >-
      5-link push recovery, command residual (VBLA gain, pitch target, stance stiffness and
      rest length, minimum swing time), PPO seed 0, 1,001,472 steps, final model; held-out
      (200 episodes, seeds 2,000,000+): 90.5 % survive vs the reference's 44.0 %
  push7-residual-ppo:
    env_id: BTSLIPWalkerPush-v0
    env_kwargs:
      action_mode: residual
      residual_scale: 0.5
      residual_cost_weight: 0.1
      reference_in_loop: true
      terrain_scan_points: 8
      target_speed: 0.8
    algo: ppo
    mode: residual
    path: push7-residual-ppo
    description: >-
      7-link push recovery, torque residual at scale 0.5 tracking 0.8 m/s, PPO with a learning
      rate decaying linearly from 1e-4 to 0, seed 0 (the best of 5 seeds on the held-out set),
      1,001,472 steps, final model; held-out (200 episodes, seeds 2,000,000+): 76.5 % survive vs
      the reference's 35.0 %
  push7-residual-ppo-robust:
    env_id: BTSLIPWalkerPush-v0
    env_kwargs:
      action_mode: residual
      residual_scale: 0.5
      residual_cost_weight: 0.1
      reference_in_loop: true
      terrain_scan_points: 8
      target_speed: 0.8
    algo: ppo
    mode: residual
    path: push7-residual-ppo-robust
    description: >-
      7-link push recovery, the push7-residual-ppo recipe trained on larger pushes (8-50 N s,
      the task's 8-30 N s here), seed 1, 2,000,896 steps, final model; held-out (200 episodes,
      seeds 2,000,000+): 69.5 % survive vs the reference's 35.0 %; survives >= 1.5x the
      reference's largest backward push at every gait phase on the robustness grid's terrain
      seeds 4,000,000-4,000,001 (at 5 of 8 phases on seeds 4,000,002-4,000,003), on the CPU it
      was measured on; on an AMD EPYC 71.0 % and 6 (5) of 8 phases
  push7-residual-ppo-backward-steps:
    env_id: BTSLIPWalkerPush-v0
    env_kwargs:
      action_mode: residual
      residual_scale: 0.5
      residual_cost_weight: 0.1
      reference_in_loop: true
      terrain_scan_points: 8
      target_speed: 0.8
      reference_params:
        fsm:
          backward_steps: true
    algo: ppo
    mode: residual
    path: push7-residual-ppo-backward-steps
    description: >-
      7-link push recovery, the push7-residual-ppo recipe on the reference with the opt-in
      backward step (FSMParams.backward_steps), seed 0 (the arm's first run, not picked on the
      held-out set), 1,001,472 steps, final model; held-out (200 episodes, seeds 2,000,000+):
      91.0 % survive vs the default reference's 35.0 % (44.0 % with backward steps alone)
