"""``BTSLIPWalker-v0``: a planar biped walking under the thesis's BTSLIP force-direction
controller, driven by raw torques or by a residual on the controller's torques."""

from __future__ import annotations

from bipedenv.envs.base import BipedEnv

__all__ = ["BTSLIPWalkerEnv"]


class BTSLIPWalkerEnv(BipedEnv):
    r"""
    ## Description
    A planar (sagittal) biped from the dissertation walks forward over a terrain: the 7-link
    flat-foot robot (trunk, femurs, shins, feet; 6 motors at the hips, knees and ankles) or the
    5-link point-foot robot (4 motors at the hips and knees). Its reference is the thesis's
    hierarchical controller (BTSLIP template, force-direction control of the trunk, VBLA foot
    placement; :class:`bipedenv.controllers.reference.ReferenceController`). In residual mode it
    runs at every physics step in the order ``mj_step1``, controller, ``mj_step2``. Torque mode
    runs the physics alone by default (the policy step is one ``mj_step`` call);
    ``reference_in_loop=True`` runs the reference there too, without applying its torques, so
    its per-leg FSM phase is observed and its torques are reported in ``info`` (10-30 % more
    time per step; ``benchmarks/throughput.py``).

    Physics runs at the model's 1 ms step (1 kHz); the policy acts every ``frame_skip`` physics
    steps, so it runs at ``1000 / frame_skip`` Hz (100 Hz for the default ``frame_skip = 10``;
    ``dt = 0.001 * frame_skip`` s).

    ## Action Space
    ``Box(-1, 1, (nu,), float32)``, one entry per motor in the order left hip, left knee(, left
    ankle), right hip, right knee(, right ankle); ``nu`` = 6 (7-link) or 4 (5-link); in
    command mode ``Box(-1, 1, (5,), float32)``, one entry per command (below). Finite
    out-of-range actions are clipped to [-1, 1]; an action with NaN or inf, of the wrong
    shape, or not of real numbers (complex, bool, text) raises ``ValueError``. An action is
    held over the ``frame_skip`` physics steps.

    - ``action_mode="torque"``: torque = action x the motor's torque limit (its ``ctrlrange``).
    - ``action_mode="residual"`` (default): torque = clip(reference torque + ``residual_scale`` x
      action x torque limit, torque limits), with the reference recomputed at every physics step.
      A zero action reproduces the reference controller exactly.
    - ``action_mode="command"``: offsets on the reference controller's commands, held for the
      policy step; the applied torques are the reference's. In order
      (:data:`bipedenv.controllers.fast_controllers.COMMANDS`; offset at action +-1,
      :func:`bipedenv.envs.base.command_bounds`): ``touchdown_mu`` the VBLA gain (foot
      placement, +-0.15 around 0.6), ``pitch_target`` the trunk-pitch target of force-direction
      control (+-0.1 rad), ``stiffness`` of the stance leg (+-25 %), its ``rest_length``
      (+-5 %), ``min_swing_time`` the shortest swing before touchdown (+-0.05 s around 0.1 s).
      A zero action reproduces the reference controller exactly; each episode starts on the
      nominal commands. Needs ``mapping="jt"`` (the compiled reference).

    ## Observation Space
    ``Box(float32)``, bounded: each entry is clipped to its bounds (far outside a walk: heights
    +-2 m, speeds +-10 m/s, pitch rate +-50 rad/s, joint speeds +-100 rad/s, joint angles
    within the joint ranges, flags in [0, 1]). The entries appear in this order; the column
    *Present* says when an entry exists (``always``, only for one robot, only in residual mode,
    only when a keyword asks for it, or all of a comma-separated list); ``{joint}`` rows are
    repeated for every motorised joint in action order, ``{side}`` rows for left then right,
    and ``terrain_ahead_{i}`` for ``i = 0 .. terrain_scan_points - 1``.
    ``env.unwrapped.observation_names`` lists the names. The phase rows are one-hot.

    | Name | Observation | Unit | Present |
    |------|-------------|------|---------|
    | x_position | hip x position (world) | m | exclude_x_position=False |
    | trunk_height | hip height above the terrain under it | m | always |
    | trunk_pitch | trunk angle from the vertical, + leaning back | rad | always |
    | trunk_x_velocity | hip forward velocity | m/s | always |
    | trunk_z_velocity | hip vertical velocity | m/s | always |
    | trunk_pitch_rate | trunk angular velocity | rad/s | always |
    | {joint}_angle | joint angle (knee: 0 straight; ankle: + toe up) | rad | always |
    | {joint}_velocity | joint angular velocity | rad/s | always |
    | {side}_heel_contact | heel sphere touches the terrain (0/1) | - | seven_link |
    | {side}_toe_contact | toe sphere touches the terrain (0/1) | - | seven_link |
    | {side}_foot_contact | point foot touches the terrain (0/1) | - | five_link |
    | {side}_phase_swing | FSM phase: swing | - | reference_in_loop |
    | {side}_phase_loading | FSM phase: heel strike to flat | - | seven_link, reference_in_loop |
    | {side}_phase_stance | FSM phase: stance | - | reference_in_loop |
    | {side}_phase_push_off | FSM phase: ankle push-off | - | seven_link, reference_in_loop |
    | {side}_phase_trailing | FSM phase: trailing, double support | - | reference_in_loop |
    | {side}_phase_lift_off | FSM phase: swing law, foot down | - | seven_link, reference_in_loop |
    | {joint}_reference_torque | reference torque / torque limit | - | residual or command |
    | terrain_ahead_{i} | terrain (i+1) x spacing ahead, minus under hip | m | terrain_scan_points |

    ``reference_in_loop``: the reference controller runs in the loop (residual mode, or torque
    mode with ``reference_in_loop=True``). The contact rows and the contact forces in ``info``
    are those of the last physics step. The contact rows come per side, contact points in order
    (left heel, left toe, right heel, right toe); the phase rows per side, phases in the order
    listed. The x position is left out
    by default so a policy cannot key on where it is.

    ## Rewards
    ``reward = reward_forward + reward_alive + reward_ctrl + reward_residual + reward_fall +
    reward_action_rate``, every term in ``info`` (terms from :mod:`bipedenv.rewards`):

    - ``reward_forward``: ``forward_reward_weight`` x the hip's mean forward speed over the step
      (m/s); with ``target_speed`` set, ``forward_reward_weight x exp(-((v - target_speed) /
      speed_tolerance)^2)`` instead.
    - ``reward_alive``: ``healthy_reward`` while the robot has not fallen (0 on the final step
      of a fall).
    - ``reward_ctrl``: ``-ctrl_cost_weight`` x the mean over motors and physics steps of
      (applied torque / limit)^2.
    - ``reward_residual``: ``-residual_cost_weight`` x mean(action^2) in residual and command
      mode, 0 in torque mode.
    - ``reward_fall``: ``-fall_penalty`` on the step that ends the episode in a fall (or a
      blow-up), else 0.
    - ``reward_action_rate``: ``-action_rate_cost_weight`` x mean((action - previous action)^2)
      (the previous action is 0 after a reset).

    ## Starting State
    ``initial_state="gait"`` (default): mid-stride on the reference controller's nominal gait
    (single support, stance side, speed, leg angles and lengths, pitch drawn from the env's
    seeded generator by the robot's ``set_initial_state``). ``"standing"``: the model's initial
    pose (legs straight, feet on the ground, at rest). Then uniform noise of
    ``+-reset_noise_scale`` on the joint angles and on every velocity. A random terrain (e.g.
    ``"rough"``) is redrawn at every reset from the same generator; domain randomisation
    (``friction_range``, ``mass_scale_range``, ``motor_strength_range``) too.

    ## Episode End
    Terminated on a fall: a non-foot geom touches the terrain (``info["fall"] =
    "contact:<geom>"``), the hip height above the terrain leaves ``healthy_height_range``
    (default 0.5-1.5 x leg length: ``"trunk_height"``) or the pitch leaves
    ``healthy_pitch_range`` (``"trunk_pitch"``); or when the physics goes unstable (MuJoCo's
    bad-acceleration/position/velocity warnings or a non-finite state: ``info["sim_unstable"] =
    True``, ``info["fall"] = "sim_unstable"``; the env never raises for it, and the
    observation stays finite and in its space). Truncated by the registration's
    ``max_episode_steps`` (2000 steps = 20 s at the default ``frame_skip``), and truncated
    (not terminated) with ``info["terrain_end"] = True`` when the hip comes within a leg
    length of either end of the ground (x from -2 m to ``terrain_x_max``, 38 m by default,
    where the 7-link's reference walk arrives after 46 s, the 5-link's after 72 s: pass a
    larger ``terrain_x_max`` for longer episodes). ``step`` and ``reset`` after ``close``
    raise ``RuntimeError``.

    ``info`` also has ``time``, ``x_position``, ``x_velocity``, ``com`` and ``com_velocity``
    (x, z), ``grf`` (per leg, (x, z) N), ``foot_contacts``, ``phases`` (per leg),
    ``reference_torques`` (N m), ``push_active``, ``push_force`` ((x, z) N), ``terrain_end``
    and ``mujoco_warnings``: the number of warnings MuJoCo issued during the step (they go to
    the ``logging`` logger ``"bipedenv"``, not to stdout or ``MUJOCO_LOG.TXT``).

    ``copy.deepcopy(env)`` and pickling continue the episode exactly: the copy has the
    original's physics state, terrain, randomised model, controller and FSM state, push
    schedule and random generator, so both give the same future for the same actions.

    ## Arguments
    ``gymnasium.make("BTSLIPWalker-v0", **kwargs)`` with (defaults in brackets):

    - ``robot`` ["seven_link"]: ``"seven_link"`` or ``"five_link"``.
    - ``action_mode`` ["residual"]: ``"torque"``, ``"residual"`` or ``"command"``.
    - ``terrain`` ["flat"]: ``"flat"``, ``"thesis"``, ``"rough"``, ``"steps"``, ``"slope"`` or a
      :class:`bipedenv.terrain.Terrain`; ``terrain_kwargs`` [None]: the named terrain's fields.
    - ``frame_skip`` [10]; ``render_mode`` [None]: ``"human"``, ``"rgb_array"``,
      ``"depth_array"``; ``width``, ``height`` [480]; ``camera_name`` ["track"]: follows the trunk.
    - ``forward_reward_weight`` [1.0], ``target_speed`` [None], ``speed_tolerance`` [0.25],
      ``healthy_reward`` [1.0], ``ctrl_cost_weight`` [0.1], ``residual_cost_weight`` [0.1],
      ``fall_penalty`` [0.0], ``action_rate_cost_weight`` [0.0].
    - ``residual_scale`` [0.2]: residual range as a fraction of each torque limit.
    - ``healthy_height_range`` [None: 0.5-1.5 x leg length], ``healthy_pitch_range`` [(-1, 1)].
    - ``initial_state`` ["gait"], ``reset_noise_scale`` [0.005].
    - ``friction`` [1.0]; ``friction_range``, ``mass_scale_range``, ``motor_strength_range``
      [None: off]: per-reset draws (see :mod:`bipedenv.randomize`).
    - ``pushes`` [()]: :class:`bipedenv.envs.pushes.Push` items or dicts
      ``{"time", "force": (fx, fz), "duration", "body"}``; ``push_rate`` [0: off] random pushes
      per second after ``push_start`` [1.0] s, magnitude ``push_magnitude_range`` [(50, 150)] N
      in a random sagittal direction, ``push_duration`` [0.2] s, on ``push_body`` ["trunk"];
      ``push_impulse_range`` [None] (N s): size random pushes by impulse instead (force =
      impulse / duration); ``push_end`` [None] s: no random push starts after it;
      ``push_direction`` ["sagittal"]: ``"sagittal"`` (uniform angle), ``"horizontal"``
      (forward or backward), ``"forward"``, ``"backward"``.
    - ``terrain_scan_points`` [0], ``terrain_scan_spacing`` [0.1] m; ``exclude_x_position``
      [True].
    - ``terrain_x_max`` [38.0] m: where the ground ends (2 to 2000 m; the 5 mm heightfield
      grows with it, 8001 columns by default, 0.4 M at 2000 m).
    - ``reference_params`` [None: the robot's defaults]: the controller's parameter dataclass,
      or a dict of its fields to override (JSON-friendly; a nested dataclass such as the
      7-link's ``fsm`` by a dict of its own), e.g. ``{"fsm": {"backward_steps": True}}`` lets
      the 7-link step backwards (``controllers.fsm.ankle_ahead``); ``mapping`` ["jt"] or
      ``"osc"``.
    - ``reference_in_loop`` [None: True in residual mode, False in torque mode]: run the
      reference controller at every physics step; in torque mode True observes its FSM phases,
      fills ``info["phases"]`` and ``info["reference_torques"]`` (otherwise ``()`` and zeros) and
      is what :class:`bipedenv.policies.ReferencePolicy` needs; False is invalid in residual
      mode.

    Every argument is checked at construction: unknown names (robot, action mode, terrain,
    terrain parameter, render mode, initial state, mapping) raise ``ValueError`` listing the
    valid choices. Numbers must be real numbers (``int``, ``float`` or numpy scalars; not
    bools, text or complex), finite and within bounds named in the message (e.g. ``friction``
    in (0, 10], reward weights within +-1e6 and the costs >= 0, ``residual_scale`` in (0, 2],
    ``frame_skip`` 1 to 1000, push forces up to 1e4 N, ``correlation_length`` of ``rough`` at
    least 5 mm); flags must be bools. A value of the wrong type raises
    :class:`bipedenv.validation.ArgumentTypeError` (both a ``TypeError`` and a
    ``ValueError``), a bad value ``ValueError``, each naming the argument.

    ## Version History
    - v0: first version. Since: ``action_mode="command"``; impulse-sized, time-bounded and
      horizontal random pushes; the ``reward_fall`` and ``reward_action_rate`` terms (zero
      by default); the push-recovery ids ``BTSLIPWalkerPush-v0`` and
      ``BTSLIPWalker5LinkPush-v0`` (``docs/envs.md``). Defaults and default trajectories are
      unchanged.
    """
