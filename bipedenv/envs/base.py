"""The machinery shared by the walking envs: model assembly, the physics loop, actions,
observations, rewards, episode end, pushes, randomisation and rendering.

The thin env classes (:mod:`bipedenv.envs.btslip_walker`) carry the defaults and the docstring
that specifies the env; this module keeps the code. Observables come from
:class:`bipedenv.physics.BipedPhysics`, reward terms from :mod:`bipedenv.rewards`.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import threading
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

from bipedenv import rewards
from bipedenv.controllers.fast_controllers import COMMANDS
from bipedenv.controllers.kernels import add_clip
from bipedenv.controllers.mapping import MAPPINGS
from bipedenv.controllers.reference import default_params, params_with
from bipedenv.envs.pushes import Push, PushGenerator, as_schedule
from bipedenv.envs.reference import ACTION_MODES, REFERENCE_MODES, Reference, phase_names
from bipedenv.models import MAX_FRICTION, ROBOTS, TERRAIN_NAME, BipedModel, build_model
from bipedenv.physics import BipedPhysics
from bipedenv.randomize import Randomization, nominal_params, randomize, sample
from bipedenv.steploop import AVAILABLE as STEP_LOOP_AVAILABLE
from bipedenv.steploop import StepLoop
from bipedenv.terrain import MAX_EXTENT, HeightfieldGrid, Terrain, make_terrain
from bipedenv.validation import ArgumentTypeError, choice, flag, integer, pair, real

__all__ = ["BipedEnv", "INITIAL_STATES", "command_bounds"]

INITIAL_STATES: tuple[str, ...] = ("gait", "standing")


def _has_display() -> bool:
    """Whether a window can open (``render_mode="human"``): GLFW aborts the process without one."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# "human" is offered only where a window can open, so tools that try every declared mode
# (gymnasium's check_env) work headless.
RENDER_MODES: tuple[str, ...] = ("rgb_array", "depth_array") + (
    ("human",) if _has_display() else ())


class _RenderModes(list):
    """The declared render modes. ``gymnasium.make`` calls ``render_mode.endswith`` on a value
    that is not among them, which crashes on a non-string (``render_mode=5``); a non-string
    counts as "in" here, so it reaches the env's own check and its ``ValueError``."""

    def __contains__(self, item: object) -> bool:
        return not isinstance(item, str) or super().__contains__(item)


# Observation bounds (the observation is clipped to them): far outside anything a walk reaches,
# finite so the space is a bounded Box.
_MAX_HEIGHT = 2.0  # m
_MAX_SPEED = 10.0  # m/s
_MAX_PITCH_RATE = 50.0  # rad/s
_MAX_JOINT_SPEED = 100.0  # rad/s
_MAX_TERRAIN = 1.0  # m, terrain ahead relative to the ground under the hip
# MuJoCo's instability warnings: it resets the state itself, so these counters are the evidence.
_UNSTABLE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


# Bounds of the numeric arguments (checked at construction, named in the error message): far
# outside anything useful, tight enough that no value makes a step hang, allocate without bound
# or give a non-finite reward.
MAX_FRAME_SKIP = 1000  # physics steps per policy step (1 s)
MAX_RENDER_SIZE = 8192  # pixels, width and height
MAX_WEIGHT = 1e6  # |reward weight|: the weighted terms and their sum stay finite
# Above 2 the clip to the torque limits makes every residual_scale the same.
MAX_RESIDUAL_SCALE = 2.0
SPEED_TOLERANCE_BOUNDS = (1e-3, 100.0)  # m/s
MAX_RESET_NOISE = 1.0  # rad, rad/s
MAX_SCAN_POINTS = 1000
MAX_SCAN_SPACING = 10.0  # m
# The ground's far end (x, m): the default grid's. terrain_x_max moves it (2 m to MAX_EXTENT).
DEFAULT_TERRAIN_X_MAX = HeightfieldGrid().x_max
MIN_TERRAIN_X_MAX = 2.0


# MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC ... The simulation is unstable")
# go to the "bipedenv" logger instead of stdout and MUJOCO_LOG.TXT in the working directory,
# and are counted per thread for info["mujoco_warnings"]. The logger has a NullHandler, so they
# are silent until the application configures logging. A handler someone installed before this
# import is kept (then the count stays 0).
LOGGER = logging.getLogger("bipedenv")
LOGGER.addHandler(logging.NullHandler())


class _WarningCount(threading.local):
    """MuJoCo warnings issued in this thread: the handler runs in the thread calling MuJoCo."""

    n = 0


_MUJOCO_WARNINGS = _WarningCount()


def _on_mujoco_warning(message: str) -> None:
    _MUJOCO_WARNINGS.n += 1
    LOGGER.warning("MuJoCo: %s", message)


if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_on_mujoco_warning)


def command_bounds(nominal: np.ndarray) -> np.ndarray:
    """The offset of each of :data:`COMMANDS` at action +-1, from the nominal values: the VBLA
    gain +-0.15 (0.6 -> 0.45..0.75), the pitch target +-0.1 rad, the stiffness +-25 % and the
    rest length +-5 % of nominal, the minimum swing time +-0.05 s (0.1 -> 0.05..0.15 s)."""
    return np.array([0.15, 0.1, 0.25 * nominal[2], 0.05 * nominal[3], 0.05])


def _choice(name: str, value: Any, choices: Sequence[Any]) -> Any:
    return choice(name, value, choices)


def _copy_model(dst: mujoco.MjModel, src: mujoco.MjModel) -> None:
    """Every array of ``src`` into ``dst`` (a model compiled from the same arguments, so of the
    same sizes), in place: everything holding ``dst`` (renderer, physics views, the compiled
    step loop) sees the change. Randomisation and a redrawn terrain change only arrays."""
    for name in dir(src):
        if name.startswith("_"):
            continue
        value = getattr(src, name)
        if isinstance(value, np.ndarray) and value.size:
            getattr(dst, name)[...] = value


def _range(name: str, value: Any) -> tuple[float, float]:
    bounds = pair(name, value)
    assert bounds is not None
    return bounds


class BipedEnv(MujocoEnv, utils.EzPickle):
    """A planar biped walking on a terrain; see :class:`~bipedenv.envs.BTSLIPWalkerEnv`."""

    metadata = {"render_modes": _RenderModes(RENDER_MODES), "render_fps": 100}

    def __init__(
        self,
        robot: str = "seven_link",
        action_mode: str = "residual",
        terrain: str | Terrain = "flat",
        terrain_kwargs: dict[str, Any] | None = None,
        frame_skip: int = 10,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str = "track",
        forward_reward_weight: float = 1.0,
        target_speed: float | None = None,
        speed_tolerance: float = 0.25,
        healthy_reward: float = 1.0,
        ctrl_cost_weight: float = 0.1,
        residual_cost_weight: float = 0.1,
        residual_scale: float = 0.2,
        healthy_height_range: tuple[float, float] | None = None,
        healthy_pitch_range: tuple[float, float] = (-1.0, 1.0),
        initial_state: str = "gait",
        reset_noise_scale: float = 0.005,
        friction: float = 1.0,
        friction_range: tuple[float, float] | None = None,
        mass_scale_range: tuple[float, float] | None = None,
        motor_strength_range: tuple[float, float] | None = None,
        pushes: Sequence[Push | dict[str, Any]] = (),
        push_rate: float = 0.0,
        push_magnitude_range: tuple[float, float] = (50.0, 150.0),
        push_duration: float = 0.2,
        push_body: str = "trunk",
        push_start: float = 1.0,
        push_impulse_range: tuple[float, float] | None = None,
        push_end: float | None = None,
        push_direction: str = "sagittal",
        fall_penalty: float = 0.0,
        action_rate_cost_weight: float = 0.0,
        terrain_scan_points: int = 0,
        terrain_scan_spacing: float = 0.1,
        exclude_x_position: bool = True,
        reference_params: Any = None,
        mapping: str = "jt",
        reference_in_loop: bool | None = None,
        terrain_x_max: float = DEFAULT_TERRAIN_X_MAX,
    ) -> None:
        # First statement: locals() holds exactly the arguments, which EzPickle rebuilds from.
        utils.EzPickle.__init__(self, **{k: v for k, v in locals().items() if k != "self"})
        self._closed = False
        self._robot = _choice("robot", robot, ROBOTS)
        self._action_mode = _choice("action_mode", action_mode, ACTION_MODES)
        self._initial_state = _choice("initial_state", initial_state, INITIAL_STATES)
        if render_mode == "human" and "human" not in RENDER_MODES:
            raise ValueError("render_mode 'human' needs a display (DISPLAY is unset); valid "
                             f"choices here: {list(RENDER_MODES)}")
        if render_mode is not None:
            _choice("render_mode", render_mode, ("human", *RENDER_MODES))
        if terrain_kwargs is not None and (not isinstance(terrain_kwargs, dict) or not all(
                isinstance(k, str) for k in terrain_kwargs)):
            raise ArgumentTypeError(
                f"terrain_kwargs must be None or a dict of terrain parameters by name, got "
                f"{terrain_kwargs!r}")
        if isinstance(terrain, Terrain):
            if terrain_kwargs:
                raise ValueError("terrain_kwargs apply to a terrain name, not a Terrain object")
            self._terrain = terrain
        elif isinstance(terrain, str):
            self._terrain = make_terrain(terrain, **(terrain_kwargs or {}))
        else:
            raise ArgumentTypeError(
                f"terrain must be a name or a bipedenv.terrain.Terrain, got {terrain!r}")
        if reference_in_loop is not None and not isinstance(reference_in_loop, bool | np.bool_):
            raise ArgumentTypeError(
                f"reference_in_loop must be None, True or False, got {reference_in_loop!r}")
        if reference_in_loop is None:
            # Torque mode is raw torques, like Gymnasium's MuJoCo envs: by default it pays
            # nothing for a controller whose torques it does not apply, and its physics step
            # is one mj_step call (benchmarks/throughput.py measures both settings).
            reference_in_loop = self._action_mode in REFERENCE_MODES
        if not reference_in_loop and self._action_mode in REFERENCE_MODES:
            raise ValueError("reference_in_loop=False is only valid with action_mode='torque': "
                             f"in {self._action_mode!r} mode the reference controller's torques "
                             "are the ones applied")
        self._reference_in_loop = bool(reference_in_loop)
        # Every number is a finite real within its bounds, every flag a bool (one rule,
        # bipedenv.validation), checked here before anything is built.
        frame_skip = integer("frame_skip", frame_skip, low=1, high=MAX_FRAME_SKIP)
        integer("width", width, low=1, high=MAX_RENDER_SIZE)
        integer("height", height, low=1, high=MAX_RENDER_SIZE)
        if not isinstance(camera_name, str):
            raise ArgumentTypeError(f"camera_name must be a camera name, got {camera_name!r}")
        weight = {"low": -MAX_WEIGHT, "high": MAX_WEIGHT}
        self._forward_reward_weight = real("forward_reward_weight", forward_reward_weight,
                                           **weight)
        self._healthy_reward = real("healthy_reward", healthy_reward, **weight)
        # Costs: >= 0, so a cost never turns into a reward for torque.
        self._ctrl_cost_weight = real("ctrl_cost_weight", ctrl_cost_weight, low=0.0,
                                      high=MAX_WEIGHT)
        self._residual_cost_weight = real("residual_cost_weight", residual_cost_weight,
                                          low=0.0, high=MAX_WEIGHT)
        self._fall_penalty = real("fall_penalty", fall_penalty, low=0.0, high=MAX_WEIGHT)
        self._action_rate_cost_weight = real("action_rate_cost_weight",
                                             action_rate_cost_weight, low=0.0, high=MAX_WEIGHT)
        self._target_speed = real("target_speed", target_speed, low=-_MAX_SPEED,
                                  high=_MAX_SPEED, none=True)
        self._speed_tolerance = real("speed_tolerance", speed_tolerance,
                                     low=SPEED_TOLERANCE_BOUNDS[0],
                                     high=SPEED_TOLERANCE_BOUNDS[1])
        self._residual_scale = real("residual_scale", residual_scale, low=0.0,
                                    high=MAX_RESIDUAL_SCALE, low_open=True)
        self._healthy_pitch_range = _range("healthy_pitch_range", healthy_pitch_range)
        if healthy_height_range is not None:
            _range("healthy_height_range", healthy_height_range)  # before the build
        self._reset_noise_scale = real("reset_noise_scale", reset_noise_scale, low=0.0,
                                       high=MAX_RESET_NOISE)
        self._friction = real("friction", friction, low=0.0, high=MAX_FRICTION, low_open=True)
        self._randomization = Randomization(friction_range, mass_scale_range, motor_strength_range)
        self._exclude_x_position = flag("exclude_x_position", exclude_x_position)
        self._frame_skip = frame_skip
        scan_points = integer("terrain_scan_points", terrain_scan_points, low=0,
                              high=MAX_SCAN_POINTS)
        scan_spacing = real("terrain_scan_spacing", terrain_scan_spacing, low=0.0,
                            high=MAX_SCAN_SPACING, low_open=True)
        self._scan_offsets = scan_spacing * np.arange(1, scan_points + 1)
        self._terrain_x_max = real("terrain_x_max", terrain_x_max, low=MIN_TERRAIN_X_MAX,
                                   high=MAX_EXTENT)
        _choice("mapping", mapping, MAPPINGS)
        params_type = type(default_params(self._robot))
        if isinstance(reference_params, Mapping):  # JSON: field overrides of the defaults
            reference_params = params_with(self._robot, reference_params)
        if reference_params is not None and not isinstance(reference_params, params_type):
            raise ArgumentTypeError(
                f"reference_params must be None, a {params_type.__name__} (the {robot} "
                f"controller's parameters) or a mapping of its fields to override, got "
                f"{reference_params!r}")
        self._pushes = PushGenerator(
            as_schedule(pushes), push_rate, push_magnitude_range,
            push_duration, push_body, push_start, push_impulse_range, push_end, push_direction,
        )

        MujocoEnv.__init__(
            self,
            str(resources.files("bipedenv.assets.mjcf").joinpath(f"{robot}.xml")),
            self._frame_skip,
            observation_space=None,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
        )

        model = self.model
        self.physics = BipedPhysics(self.biped, self.data)
        self._contacts = self.physics.scan_contacts(forces=False)
        self._trunk_height = self.physics.trunk_height()
        info = self.biped.info
        bodies = [model.body(i).name for i in range(1, model.nbody)]
        for body in self._pushes.bodies:
            _choice("push body", body, bodies)
        _choice("camera_name", camera_name, [model.camera(i).name for i in range(model.ncam)])
        self._push_body_ids = {b: model.body(b).id for b in self._pushes.bodies}
        self._hfield_id = model.hfield(TERRAIN_NAME).id
        lo, hi = model.actuator_ctrlrange.T.copy()
        self._ctrl_low, self._ctrl_high = lo, hi
        self._ctrl_center, self._ctrl_scale = 0.5 * (hi + lo), 0.5 * (hi - lo)
        self._nominal = nominal_params(self.biped)
        # The trunk body starts with the feet on flat ground and the legs straight: its height
        # is the leg length the height limits are fractions of.
        leg_length = float(model.body(info.trunk).pos[2])
        self._healthy_height_range = _range(
            "healthy_height_range",
            healthy_height_range if healthy_height_range is not None
            else (0.5 * leg_length, 1.5 * leg_length),
        )
        # The ground ends at the grid's ends: the episode is truncated once the hip comes
        # within a leg length of either (no foot can then reach past the edge).
        grid = self.biped.profile.grid
        self._x_inside = (grid.x_min + leg_length, grid.x_max - leg_length)
        self._reference = Reference(self.biped, reference_params, mapping)
        self._phase_names = phase_names(self._robot)
        self._phase_index = {p: i for i, p in enumerate(self._phase_names)}
        self._phase_buf = np.zeros(len(self._phase_names) * len(info.sides))
        self._obs_names, low, high = self._observation_layout()
        self._obs_low, self._obs_high = low, high
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_buf = np.zeros(low.size)
        self._obs_out = np.zeros(low.size, dtype=np.float32)
        self._reference_ctrl = np.zeros(model.nu)
        self._applied = np.zeros((self.frame_skip, model.nu))
        self._push_force = np.zeros(2)
        # The compiled policy-step loop (bipedenv.steploop) where the reference is the fast
        # implementation (or absent); the Python loop otherwise (e.g. the OSC mapping).
        fast = not self._reference_in_loop or self._reference.controller.implementation == "fast"
        self._step_loop = (StepLoop(robot, self._reference_in_loop,
                                    self._action_mode in REFERENCE_MODES)
                           if STEP_LOOP_AVAILABLE and fast else None)
        if self._action_mode == "command":
            if self._step_loop is None:
                raise ValueError("action_mode='command' offsets the compiled reference's "
                                 f"commands: it needs mapping='jt' (got mapping={mapping!r})")
            impl = self._reference.controller.impl
            self._command_slots = impl.command_slots
            self._command_nominal = impl.kernel_params[self._command_slots].copy()
            self._command_bounds = command_bounds(self._command_nominal)
        self._zero_offset = np.zeros(model.nu)
        self._last_action = np.zeros(self.action_space.shape)  # for the action-rate cost
        push_bodies = sorted(self._push_body_ids)
        self._push_column = {b: i for i, b in enumerate(push_bodies)}
        self._push_body_array = np.array([self._push_body_ids[b] for b in push_bodies],
                                         dtype=np.int64)
        self._push_steps = np.zeros((self.frame_skip, len(push_bodies), 2))
        self._warnings0 = 0
        # Views into this MjData's warning counters, looked up once (read every policy step).
        self._warning_stats = [self.data.warning[w] for w in _UNSTABLE_WARNINGS]

    # --- construction ------------------------------------------------------------------------
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        self.biped: BipedModel = build_model(self._robot, self._terrain, friction=self._friction,
                                             grid=HeightfieldGrid(x_max=self._terrain_x_max))
        model = self.biped.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        # The video rate is the policy rate; MujocoEnv checks it right after this returns.
        fps = int(np.round(1.0 / (model.opt.timestep * self._frame_skip)))
        self.metadata = {**self.metadata, "render_fps": fps}
        return model, mujoco.MjData(model)

    def _set_action_space(self) -> spaces.Box:
        n = len(COMMANDS) if self._action_mode == "command" else self.model.nu
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        return self.action_space

    def _observation_layout(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        model, info = self.model, self.biped.info
        rows: list[tuple[str, float, float]] = []
        if not self._exclude_x_position:
            grid = self.biped.profile.grid
            rows.append(("x_position", grid.x_min, grid.x_max))
        rows += [
            ("trunk_height", -_MAX_HEIGHT, _MAX_HEIGHT),
            ("trunk_pitch", -np.pi, np.pi),
            ("trunk_x_velocity", -_MAX_SPEED, _MAX_SPEED),
            ("trunk_z_velocity", -_MAX_SPEED, _MAX_SPEED),
            ("trunk_pitch_rate", -_MAX_PITCH_RATE, _MAX_PITCH_RATE),
        ]
        for j in info.actuated_joints:
            lo, hi = model.joint(j).range
            rows.append((f"{j}_angle", float(lo), float(hi)))
        rows += [(f"{j}_velocity", -_MAX_JOINT_SPEED, _MAX_JOINT_SPEED)
                 for j in info.actuated_joints]
        rows += [(f"{g}_contact", 0.0, 1.0) for g in info.foot_geoms]
        if self._reference_in_loop:
            rows += [(f"{s}_phase_{p}", 0.0, 1.0)
                     for s in info.sides for p in self._phase_names]
        if self._action_mode in REFERENCE_MODES:
            rows += [(f"{a}_reference_torque", -1.0, 1.0) for a in info.actuated_joints]
        rows += [(f"terrain_ahead_{i}", -_MAX_TERRAIN, _MAX_TERRAIN)
                 for i in range(self._scan_offsets.size)]
        names = tuple(r[0] for r in rows)
        low = np.array([r[1] for r in rows], dtype=np.float32)
        high = np.array([r[2] for r in rows], dtype=np.float32)
        return names, low, high

    # --- public read-outs --------------------------------------------------------------------
    @property
    def robot(self) -> str:
        return self._robot

    @property
    def action_mode(self) -> str:
        return self._action_mode

    @property
    def reference_in_loop(self) -> bool:
        """Whether the reference controller runs at every physics step (always in residual mode)."""
        return self._reference_in_loop

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of each observation entry, in order (documented in the class docstring)."""
        return self._obs_names

    @property
    def terrain(self) -> Terrain:
        """The terrain of the current episode."""
        return self.biped.terrain

    def normalized_reference(self) -> np.ndarray:
        """The reference controller's latest torques divided by the torque limits."""
        return (self._reference_ctrl - self._ctrl_center) / self._ctrl_scale

    @property
    def residual_scale(self) -> float:
        """Residual action scale (fraction of each torque limit per unit action)."""
        return self._residual_scale

    def set_residual_scale(self, value: float) -> None:
        """Change the residual scale from the next step on (the training recipe's ramp,
        ``bipedenv.callbacks.ResidualScaleRamp``); same bounds as the constructor argument."""
        self._residual_scale = real("residual_scale", value, low=0.0, high=MAX_RESIDUAL_SCALE,
                                    low_open=True)

    @property
    def pushes(self) -> tuple[Push, ...]:
        """The explicit push schedule (the random pushes of ``push_rate`` are drawn on top)."""
        return self._pushes.schedule

    def set_pushes(self, pushes: Sequence[Push | dict]) -> None:
        """Replace the explicit push schedule from the next step on, keeping the episode: each
        push acts over its own time window (one whose window has passed does nothing). Each is
        on a body the env was built to push (the constructor's pushes' and ``push_body``): the
        per-step push buffers are laid out at construction."""
        schedule = as_schedule(pushes)
        for push in schedule:
            _choice("push body", push.body, list(self._push_body_ids))
        self._pushes.schedule = schedule

    # --- episode -----------------------------------------------------------------------------
    def reset_model(self) -> np.ndarray:
        self._check_open("reset")
        model, data, rng = self.model, self.data, self.np_random
        if self._terrain.is_random:
            self.biped.set_terrain(self._terrain.reseeded(int(rng.integers(2**31 - 1))))
            self._upload_terrain()
        if self._randomization.enabled:
            randomize(self.biped, data, sample(self._nominal, self._randomization, rng))
            mujoco.mj_resetData(model, data)  # mj_setConst used data as scratch
        if self._initial_state == "gait":
            self._reference.set_initial_state(model, data, rng)
        noise = self._reset_noise_scale
        if noise > 0:
            phys = self.physics
            data.qpos[phys.joint_qpos] += rng.uniform(-noise, noise, phys.joint_qpos.size)
            data.qvel[:] += rng.uniform(-noise, noise, model.nv)
        mujoco.mj_forward(model, data)
        self._contacts = self.physics.scan_contacts(forces=False)
        self._trunk_height = self.physics.trunk_height()
        self._pushes.reset(rng)
        self._push_force[:] = 0.0
        self._last_action[:] = 0.0
        if self._action_mode == "command":  # a new episode starts on the nominal commands
            params = self._reference.controller.impl.kernel_params
            params[self._command_slots] = self._command_nominal
        if self._reference_in_loop:
            self._reference_ctrl[:] = self._reference.reset(model, data)
        self._warnings0 = self._warning_count()
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        return self._info(fall="", unstable=False, x_velocity=0.0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._closed:
            self._check_open("step")
        act = self._check_action(action)
        phys = self.physics
        x_before = phys.hip_x
        warnings_before = _MUJOCO_WARNINGS.n
        ctrl_cost, unstable = self._simulate(act)
        # No mj_forward here: the observation reads qpos/qvel (current) and the contacts of the
        # last physics step (as the controller and MuJoCo's sensors see them); a forward pass
        # per policy step would cost more than half an mj_step for nothing the loop needs.
        self._contacts = phys.scan_contacts(forces=False)
        # A blown-up state may hold NaN/inf: the terrain lookup returns NaN for it (never
        # raises), and the instability decides the episode end before any height check.
        self._trunk_height = phys.trunk_height()
        fall = "sim_unstable" if unstable else self._fall_cause()
        terminated = bool(fall)
        lo, hi = self._x_inside
        terrain_end = not terminated and not lo <= phys.hip_x <= hi
        x_velocity = 0.0 if unstable else rewards.forward_progress(x_before, phys.hip_x, self.dt)

        if self._target_speed is None or unstable:  # a blow-up earns no tracking reward
            forward = x_velocity
        else:
            forward = rewards.speed_tracking(x_velocity, self._target_speed, self._speed_tolerance)
        residual = (rewards.quadratic_cost(act) if self._action_mode in REFERENCE_MODES
                    else 0.0)
        terms = {
            "reward_forward": self._forward_reward_weight * forward,
            "reward_alive": self._healthy_reward * rewards.alive(not terminated),
            "reward_ctrl": -self._ctrl_cost_weight * ctrl_cost,
            "reward_residual": -self._residual_cost_weight * residual,
        }
        reward = terms["reward_forward"] + terms["reward_alive"] + terms["reward_ctrl"]
        reward += terms["reward_residual"]
        # The push-recovery terms: zero weights (the default) leave the reward as it was.
        terms["reward_fall"] = -self._fall_penalty if terminated else 0.0
        if self._action_rate_cost_weight:
            terms["reward_action_rate"] = -self._action_rate_cost_weight * (
                rewards.quadratic_cost(act - self._last_action))
            self._last_action[:] = act
        else:  # -0.0 x cost, without computing the cost on this per-step path
            terms["reward_action_rate"] = -0.0
        reward += terms["reward_fall"] + terms["reward_action_rate"]
        obs = self._get_obs()
        info = {**self._info(fall, unstable, x_velocity, terrain_end,
                             _MUJOCO_WARNINGS.n - warnings_before), **terms}
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, terrain_end, info

    def _check_open(self, method: str) -> None:
        if self._closed:
            raise RuntimeError(f"{method}() on a closed env: close() freed it; make a new env "
                               f"(gymnasium.make) to go on")

    def close(self) -> None:
        """Free the renderer; the env refuses ``step`` and ``reset`` afterwards."""
        self._closed = True
        super().close()

    # --- copies ------------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """The constructor arguments (as EzPickle keeps them) and the episode's state, so that
        ``copy.deepcopy`` and pickle give an env that continues the episode exactly."""
        state = utils.EzPickle.__getstate__(self)
        state["episode"] = {
            # The model: randomisation and a redrawn terrain change it in place.
            "model": self.model,
            # All of MjData (state, warm start, contacts, warning counters, ...): copied back
            # whole, so the next step is the one the original takes, without an mj_forward.
            "data": self.data,
            "profile": self.biped.profile,
            "friction": self.biped.friction,
            "controller": self._reference.controller,
            "phases": self._reference._phases,
            "pushes": self._pushes,
            "np_random": self._np_random,
            "np_random_seed": self._np_random_seed,
            "contacts": self._contacts,
            "trunk_height": self._trunk_height,
            "reference_ctrl": self._reference_ctrl,
            "push_force": self._push_force,
            "warnings0": self._warnings0,
            "residual_scale": self._residual_scale,  # a training ramp may change it
            "last_action": self._last_action,
            "closed": self._closed,
        }
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Built in place from the arguments (not EzPickle's way, which builds another env and
        # copies its __dict__, leaving anything bound to that other object), then the episode
        # state is written over the fresh one.
        type(self).__init__(self, *state["_ezpickle_args"], **state["_ezpickle_kwargs"])
        episode = state.get("episode")
        if episode is None:  # pickled by EzPickle alone: a fresh env, as before
            return
        _copy_model(self.model, episode["model"])
        # Into this env's own MjData (same object, same buffers): every view onto it stays valid.
        mujoco.mj_copyData(self.data, self.model, episode["data"])
        self.biped.profile = episode["profile"]
        self.biped.friction = episode["friction"]
        self._reference.restore(episode["controller"], episode["phases"])
        self._pushes = episode["pushes"]
        self._np_random = episode["np_random"]
        self._np_random_seed = episode["np_random_seed"]
        self._contacts = episode["contacts"]
        self._trunk_height = episode["trunk_height"]
        self._reference_ctrl[:] = episode["reference_ctrl"]
        self._push_force[:] = episode["push_force"]
        self._warnings0 = episode["warnings0"]
        self._residual_scale = episode["residual_scale"]
        self._last_action[:] = episode["last_action"]
        self._closed = episode["closed"]

    def _check_action(self, action: Any) -> np.ndarray:
        try:
            act = np.asarray(action)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be a numeric array, got {action!r}") from err
        if act.dtype.kind not in "iuf":
            # Real numbers only: a complex action would lose its imaginary part and a bool
            # array would read as 0/1 torques without a word.
            raise ValueError(f"action must be a numeric array of real numbers (int or float), "
                             f"got dtype {act.dtype}: {action!r}")
        act = act.astype(np.float64, copy=False)
        if act.shape != self.action_space.shape:
            raise ValueError(
                f"action has shape {act.shape}, expected {self.action_space.shape} "
                f"(one entry per actuator: {list(self.biped.info.actuated_joints)})"
            )
        if not np.isfinite(act).all():
            raise ValueError(f"action contains NaN or inf: {act}")
        # Documented: finite out-of-range actions are clipped (ufuncs: np.clip's Python wrapper
        # costs more than the arithmetic on a 6-vector; a new array, never the caller's).
        return np.minimum(np.maximum(act, -1.0), 1.0)

    def _simulate(self, act: np.ndarray) -> tuple[float, bool]:
        """``frame_skip`` physics steps; returns the mean squared normalised torque and whether
        the physics went unstable."""
        model, data = self.model, self.data
        residual = self._action_mode in REFERENCE_MODES  # the reference's torques are applied
        lo, hi = self._ctrl_low, self._ctrl_high
        pushes = self._pushes.enabled
        t0 = float(data.time)
        if not residual:
            # Torque mode: the torques are constant over the policy step, so one row gives the
            # cost (the same arithmetic with or without the reference in the loop).
            torque = np.minimum(np.maximum(act * self._ctrl_scale + self._ctrl_center, lo), hi)
            cost = rewards.quadratic_cost((torque - self._ctrl_center) / self._ctrl_scale)
            data.ctrl[:] = torque  # the controller never writes data.ctrl
            if not self._reference_in_loop and not pushes:
                mujoco.mj_step(model, data, nstep=self.frame_skip)  # one C call for all steps
                return cost, self._unstable(t0)
        elif self._action_mode == "command":
            # The commands hold for the policy step; the torques are the reference's (plus a
            # zero residual: clip(reference + 0) is the reference, bit for bit).
            params = self._reference.controller.impl.kernel_params
            params[self._command_slots] = self._command_nominal + self._command_bounds * act
            offset = self._zero_offset
        else:
            offset = self._residual_scale * act * self._ctrl_scale
        applied = self._applied  # residual mode: the torques of each physics step, for the cost
        in_loop = self._reference_in_loop
        if self._step_loop is not None:
            # One compiled call for all frame_skip steps, the GIL released (bipedenv.steploop).
            impl = self._reference.controller.impl if in_loop else None
            # (push bodies, per-step forces); without pushes the loop's own empty defaults
            push_args = self._push_schedule(t0) if pushes else ()
            self._step_loop.run(model, data, impl, self.frame_skip,
                                offset if residual else self._zero_offset, lo, hi, applied,
                                *push_args)
            if in_loop:
                self._reference.stepped()
                self._reference_ctrl[:] = impl.ctrl
        else:
            self._python_loop(residual, offset if residual else self._zero_offset,
                              self._push_schedule(t0) if pushes else None)
        if residual:
            cost = rewards.quadratic_cost((applied - self._ctrl_center) / self._ctrl_scale)
        return cost, self._unstable(t0)

    def _python_loop(self, residual: bool, offset: np.ndarray,
                     pushes: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The policy step's physics loop in Python: the reference of the "python"
        implementation (e.g. the OSC mapping), or where the compiled loop is unavailable."""
        model, data = self.model, self.data
        lo, hi = self._ctrl_low, self._ctrl_high
        applied = self._applied
        in_loop = self._reference_in_loop
        compute = self._reference.compute
        ctrl = data.ctrl
        ref = self._reference_ctrl
        # This loop runs at every physics step: no allocation, one call per operation.
        for k in range(self.frame_skip):
            if pushes is not None:  # the compiled loop's push rows, written the same way
                bodies, forces = pushes
                xfrc = data.xfrc_applied
                for b, body in enumerate(bodies):
                    xfrc[body, :] = 0.0
                    xfrc[body, 0] += forces[k, b, 0]
                    xfrc[body, 2] += forces[k, b, 1]
            mujoco.mj_step1(model, data)
            if in_loop:
                # The reference runs at every physics step in both modes: its FSM phase is
                # observed, and in residual mode its torques are the base of the action.
                ref = compute(model, data)
            if residual:
                add_clip(ref, offset, lo, hi, applied[k], ctrl)
            mujoco.mj_step2(model, data)
        if in_loop:
            self._reference_ctrl[:] = ref

    def _push_schedule(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        """The push forces of each physics step of this policy step (both physics loops apply
        them): the generator is asked at the times the steps will have (MuJoCo advances
        ``time += timestep``), once per step in order, so its draws are those of a per-step
        lookup; ``info["push_force"]`` is the last step's total."""
        forces = self._push_steps
        forces[:] = 0.0
        column = self._push_column
        rng = self.np_random
        ts = self.model.opt.timestep
        t = t0
        total = self._push_force
        for k in range(self.frame_skip):
            total[:] = 0.0
            for push in self._pushes.active(t, rng):
                row = forces[k, column[push.body]]
                row[0] += push.force[0]
                row[1] += push.force[1]
                total += push.force
            t += ts
        return self._push_body_array, forces

    def _unstable(self, t0: float) -> bool:
        """Whether the physics blew up during the policy step: MuJoCo's bad qacc/qpos/qvel
        warnings (it auto-resets the state, which also rewinds the clock), or a non-finite
        state (a dot product is NaN or inf when any entry is: one reduction per array)."""
        data = self.data
        return (self._warning_count() > self._warnings0
                or data.time < t0
                or not math.isfinite(data.qpos.dot(data.qpos) + data.qvel.dot(data.qvel)))

    def _warning_count(self) -> int:
        return sum(w.number for w in self._warning_stats)

    def _fall_cause(self) -> str:
        phys = self.physics
        touching = self._contacts.non_foot_geom
        if touching is not None:
            return f"contact:{touching}"
        lo, hi = self._healthy_height_range
        if not lo <= self._trunk_height <= hi:
            return "trunk_height"
        lo, hi = self._healthy_pitch_range
        if not lo <= phys.pitch <= hi:
            return "trunk_pitch"
        return ""

    # --- observation and info ----------------------------------------------------------------
    def _get_obs(self) -> np.ndarray:
        # Written into one preallocated buffer in the documented order (no per-step concatenation
        # of small arrays: this runs every policy step).
        phys, data, buf = self.physics, self.data, self._obs_buf
        i = 0
        if not self._exclude_x_position:
            buf[0] = phys.hip_x
            i = 1
        buf[i] = self._trunk_height
        buf[i + 1] = data.qpos[phys.qpos_pitch]
        buf[i + 2] = data.qvel[phys.dof_x]
        buf[i + 3] = data.qvel[phys.dof_z]
        buf[i + 4] = data.qvel[phys.dof_pitch]
        i += 5
        nj = phys.joint_qpos.size
        buf[i: i + nj] = data.qpos[phys.joint_qpos]
        buf[i + nj: i + 2 * nj] = data.qvel[phys.joint_dof]
        i += 2 * nj
        nc = phys.foot_geom_ids.size
        buf[i: i + nc] = self._contacts.foot_contacts
        i += nc
        if self._reference_in_loop:
            n = len(self._phase_names) * len(self.biped.info.sides)
            buf[i: i + n] = self._phase_one_hot()
            i += n
        if self._action_mode in REFERENCE_MODES:
            buf[i: i + self.model.nu] = self.normalized_reference()
            i += self.model.nu
        if self._scan_offsets.size:
            buf[i:] = phys.terrain_ahead(self._scan_offsets)
        if not np.isfinite(buf).all():
            # An unstable step can leave non-finite values behind: keep the observation in its
            # space.
            np.nan_to_num(buf, copy=False, nan=0.0, posinf=np.inf, neginf=-np.inf)
        out = self._obs_out
        np.maximum(buf, self._obs_low, out=out, casting="same_kind")
        np.minimum(out, self._obs_high, out=out)
        return out.copy()  # a fresh array per step: callers may keep observations

    def _phase_one_hot(self) -> np.ndarray:
        out = self._phase_buf
        out[:] = 0.0
        n = len(self._phase_names)
        for i, p in enumerate(self._reference.phases()):
            out[i * n + self._phase_index[p]] = 1.0
        return out

    def _info(self, fall: str, unstable: bool, x_velocity: float, terrain_end: bool = False,
              mujoco_warnings: int = 0) -> dict[str, Any]:
        phys = self.physics
        return {
            "time": float(self.data.time),
            "x_position": phys.hip_x,
            "x_velocity": x_velocity,
            "com": phys.com(),
            "com_velocity": phys.com_velocity(),
            "grf": phys.body_grf(),
            "foot_contacts": self._contacts.foot_contacts.copy(),
            "phases": tuple(self._reference.phases()) if self._reference_in_loop else (),
            "reference_torques": self._reference_ctrl.copy(),
            "push_active": bool(np.any(self._push_force != 0.0)),
            "push_force": self._push_force.copy(),
            "fall": fall,
            "sim_unstable": unstable,
            "terrain_end": terrain_end,
            "mujoco_warnings": mujoco_warnings,
        }

    # --- rendering ---------------------------------------------------------------------------
    def _upload_terrain(self) -> None:
        """Send the new hfield to every open render context so the picture shows it."""
        for viewer in self.mujoco_renderer._viewers.values():
            viewer.make_context_current()
            mujoco.mjr_uploadHField(self.model, viewer.con, self._hfield_id)

