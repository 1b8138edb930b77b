"""The 7-link reference controller (controllers/seven_link.py) on the MuJoCo model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest
from bipedenv.controllers.fsm import Phase
from bipedenv.controllers.reference import ReferenceController
from bipedenv.controllers.seven_link import (
    NOMINAL_START,
    InitialStateDistribution,
    SevenLinkController,
    SevenLinkParams,
    set_initial_state,
)

from bipedenv.models import build_model
from bipedenv.physics import BipedPhysics
from bipedenv.terrain import Terrain, thesis_terrain

SEED = 3
WALK_SECONDS = 5.0
# Nominal gait: ~0.8 m/s; 3 m in 5 s leaves room for the first-step transient.
MIN_DISTANCE = 3.0
MIN_STEPS = 10
SETTLE_SECONDS = 2.0  # the targets' trunk band and speed are judged after this


@dataclass
class Walk:
    model: mujoco.MjModel
    distance: float = 0.0
    fell: str | None = None
    ctrl: list[np.ndarray] = field(default_factory=list)
    modes: set[str] = field(default_factory=set)
    thesis_states: set[int] = field(default_factory=set)
    lengths: list[float] = field(default_factory=list)
    touchdown_angles: list[float] = field(default_factory=list)
    stance_fz: list[float] = field(default_factory=list)
    pitch_late: list[float] = field(default_factory=list)
    stance_sides: set[str | None] = field(default_factory=set)
    double_support_steps: int = 0
    steps: int = 0
    late_speed: float = float("nan")  # hip speed after SETTLE_SECONDS (m/s)


def simulate(terrain: Terrain | None, seed: int, seconds: float) -> Walk:
    """Walk from ``set_initial_state`` with ``seed``; stops at a fall (a non-foot geom on the
    ground or the hip below half its starting height)."""
    biped = build_model("seven_link", terrain)
    model = biped.model
    data = mujoco.MjData(model)
    set_initial_state(model, data, np.random.default_rng(seed))
    controller = SevenLinkController(model)
    physics = BipedPhysics(biped, data)
    out = Walk(model=model)
    x0 = float(physics.hip_position()[0])
    hip0 = physics.trunk_height()
    x_late = None
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data)
        data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
        st = controller.state
        out.ctrl.append(ctrl.copy())
        out.thesis_states.add(st.thesis_state)
        out.touchdown_angles.append(st.touchdown_angle)
        out.stance_sides.add(st.stance)
        out.double_support_steps += st.double_support
        for log in st.legs.values():
            out.modes.add(log.mode)
            out.lengths.append(log.length)
            if log.mode in ("loading", "stance", "push_off"):
                out.stance_fz.append(log.force_z)
        if data.time > SETTLE_SECONDS:
            out.pitch_late.append(physics.pitch)
            if x_late is None:
                x_late = (data.time, float(physics.hip_position()[0]))
        bad = physics.non_foot_ground_contact()
        if bad is not None or physics.trunk_height() < 0.5 * hip0:
            out.fell = bad or "hip low"
            break
    x_end = float(physics.hip_position()[0])
    out.distance = x_end - x0
    if x_late is not None and data.time > x_late[0]:
        out.late_speed = (x_end - x_late[1]) / (data.time - x_late[0])
    out.steps = controller.state.steps
    return out


@pytest.fixture(scope="module")
def walk() -> Walk:
    return simulate(None, SEED, WALK_SECONDS)


def test_walks_five_seconds_on_flat_ground(walk: Walk) -> None:
    assert walk.fell is None
    assert walk.distance > MIN_DISTANCE
    assert walk.steps >= MIN_STEPS
    assert 0.6 < walk.late_speed < 0.9  # target band around the thesis's ~0.75 m/s


@pytest.mark.parametrize("terrain", [None, thesis_terrain("seven_link")], ids=["flat", "thesis"])
# Seed 0 (~9 s a walk here) runs by default; seed 11 (~13-15 s) stays in the slow set.
@pytest.mark.parametrize("seed", [0, pytest.param(11, marks=pytest.mark.slow)])
def test_walks_thirty_seconds(terrain: Terrain | None, seed: int) -> None:
    result = simulate(terrain, seed, 30.0)
    assert result.fell is None
    assert 0.6 < result.late_speed < 0.9
    assert np.all(np.abs(np.array(result.pitch_late)) < 0.2)


def test_torques_within_actuator_limits(walk: Walk) -> None:
    ctrl = np.array(walk.ctrl)
    lo = walk.model.actuator_ctrlrange[:, 0]
    hi = walk.model.actuator_ctrlrange[:, 1]
    assert np.all(np.isfinite(ctrl))
    assert np.all(ctrl >= lo) and np.all(ctrl <= hi)
    # the ankles are used: push-off spikes reach the push-off gain's torque
    ankles = [walk.model.actuator(f"{s}_ankle").id for s in ("left", "right")]
    assert ctrl[:, ankles].min() < -10.0


def test_logged_internals_are_sane(walk: Walk) -> None:
    valid = {p.value for p in Phase}
    assert walk.modes <= valid
    # every phase of the cycle occurs, including double support and push-off
    assert {"swing", "loading", "stance", "push_off", "trailing"} <= walk.modes
    assert {1, 2, 3, 4} <= walk.thesis_states
    assert walk.stance_sides >= {"left", "right"} and None not in walk.stance_sides
    assert walk.double_support_steps > 0
    lengths = np.array(walk.lengths)
    assert lengths.min() > 0.35 and lengths.max() < 0.565  # retracted .. straight leg
    # VBLA at ~0.8 m/s puts the foot 15-35 degrees ahead
    td = np.array(walk.touchdown_angles[1000:])
    assert np.all(td > math.pi / 2 + 0.2) and np.all(td < math.pi / 2 + 0.65)
    # the desired stance GRF pushes up (F_r >= 0, beta inside the feasible set)
    assert min(walk.stance_fz) >= 0.0 and max(walk.stance_fz) > 300.0
    # trunk oscillates about the thesis's -pi/40
    pitch = np.array(walk.pitch_late)
    assert abs(pitch.mean() + math.pi / 40) < 0.05 and np.ptp(pitch) < 0.1


def test_jacobian_transpose_matches_world_force() -> None:
    """Hip and knee torques are J^T F for the logged force on the hip, J = d(p_hip - p_ankle)/dq."""
    biped = build_model("seven_link")
    model = biped.model
    data = mujoco.MjData(model)
    set_initial_state(model, data, None)
    controller = SevenLinkController(model)
    mujoco.mj_step1(model, data)
    ctrl = controller(model, data).copy()
    jac_hip = np.zeros((3, model.nv))
    jac_ankle = np.zeros((3, model.nv))
    checked = 0
    for side, log in controller.state.legs.items():
        mujoco.mj_jacSite(model, data, jac_hip, None, model.site("hip").id)
        mujoco.mj_jacSite(model, data, jac_ankle, None, model.site(f"{side}_ankle").id)
        jac = (jac_hip - jac_ankle)[[0, 2]]
        for part in ("hip", "knee"):
            dof = model.joint(f"{side}_{part}").dofadr[0]
            expected = jac[:, dof] @ np.array([log.force_x, log.force_z])
            lo, hi = model.actuator_ctrlrange[model.actuator(f"{side}_{part}").id]
            if lo < expected < hi:
                assert ctrl[model.actuator(f"{side}_{part}").id] == pytest.approx(expected,
                                                                                   abs=1e-9)
                checked += 1
    assert checked >= 3


def test_initial_state_is_mid_stride_and_seeded() -> None:
    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    stance = set_initial_state(model, data, np.random.default_rng(7), stance="right")
    assert stance == "right"
    radius = model.geom("right_heel").size[0]
    for part in ("heel", "toe"):
        assert data.geom_xpos[model.geom(f"right_{part}").id, 2] == pytest.approx(radius,
                                                                                   abs=1e-9)
        # stance foot at rest on the ground
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM,
                                 model.geom(f"right_{part}").id, vel, 0)
        assert np.abs(vel[3:]).max() < 1e-9
    for part in ("heel", "toe"):  # swing foot clear of the ground
        assert data.geom_xpos[model.geom(f"left_{part}").id, 2] > radius + 0.01
    pitch = data.qpos[model.joint("rooty").qposadr[0]]
    assert NOMINAL_START.pitch[0] <= pitch <= NOMINAL_START.pitch[1]
    assert NOMINAL_START.speed[0] <= data.qvel[model.joint("rootx").dofadr[0]] <= (
        NOMINAL_START.speed[1])
    first = data.qpos.copy()
    set_initial_state(model, data, np.random.default_rng(7), stance="right")
    np.testing.assert_array_equal(first, data.qpos)
    set_initial_state(model, data, np.random.default_rng(8), stance="right")
    assert not np.array_equal(first, data.qpos)
    set_initial_state(model, data, None)
    assert data.qpos[model.joint("rooty").qposadr[0]] == pytest.approx(-math.pi / 40)
    assert data.qvel[model.joint("rootx").dofadr[0]] == pytest.approx(0.75)


def test_osc_mapping_runs_and_clips() -> None:
    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    set_initial_state(model, data, None)
    controller = ReferenceController(model, "seven_link", mapping="osc")
    lo = model.actuator_ctrlrange[:, 0]
    hi = model.actuator_ctrlrange[:, 1]
    for _ in range(300):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data)
        assert np.all(np.isfinite(ctrl)) and np.all(ctrl >= lo) and np.all(ctrl <= hi)
        data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
    assert data.qpos[model.joint("rootz").qposadr[0]] + model.body("trunk").pos[2] > 0.45


def test_reset_restarts_from_the_lower_foot() -> None:
    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    set_initial_state(model, data, None, stance="right")
    controller = SevenLinkController(model)
    mujoco.mj_step1(model, data)
    controller(model, data)
    assert controller.state.stance == "right"
    set_initial_state(model, data, None, stance="left")
    controller.reset()
    assert controller.state.stance is None and controller.state.steps == 0
    mujoco.mj_step1(model, data)
    controller(model, data)
    assert controller.state.stance == "left"


def test_bad_input_raises() -> None:
    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    with pytest.raises(ValueError, match="mapping"):
        SevenLinkController(model, mapping="pd")
    with pytest.raises(ValueError, match="SevenLinkParams"):
        SevenLinkController(model, params={"k": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k must"):
        SevenLinkParams(k=-1.0)
    with pytest.raises(ValueError, match="mu"):
        SevenLinkParams(mu=1.5)
    with pytest.raises(ValueError, match="swing_ankle"):
        SevenLinkParams(swing_ankle=2.0)
    with pytest.raises(ValueError, match="stance side"):
        set_initial_state(model, data, None, stance="middle")
    with pytest.raises(ValueError, match="speed"):
        InitialStateDistribution(speed=(0.9, 0.6))
    with pytest.raises(ValueError, match="rng"):
        set_initial_state(model, data, 3)  # type: ignore[arg-type]


def test_copies_and_pickles_continue_identically() -> None:
    """A deepcopy or pickle mid-walk carries the gait state but no MjData, and steps the same."""
    import copy
    import pickle

    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    set_initial_state(model, data, np.random.default_rng(1))
    controller = SevenLinkController(model)
    for _ in range(700):  # past the first touchdown
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controller(model, data)
        mujoco.mj_step2(model, data)
    assert controller.state.steps >= 1
    state = controller.__getstate__()
    assert not any(isinstance(v, mujoco.MjData) for v in state.values())
    clones = [copy.deepcopy(controller), pickle.loads(pickle.dumps(controller))]
    runs = []
    for c in [controller, *clones]:
        d = copy.copy(data)
        out = []
        for _ in range(300):
            mujoco.mj_step1(model, d)
            out.append(c(model, d).copy())
            d.ctrl[:] = out[-1]
            mujoco.mj_step2(model, d)
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
