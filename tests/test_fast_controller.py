"""The "fast" (numba kernel) reference controllers against the straightforward Python ones.

Both implementations call the same laws and FSM rules (controllers/laws.py, controllers/fsm.py;
the kernels compile them): what these tests compare is the rest, the per-leg dispatch and state
(Python objects vs flat arrays) and the virtual-leg geometry (``mj_jacSite`` vs the kernels'
own Jacobian columns, equal to the last bits only). Equivalence: both implementations are called
on the same ``MjData`` at every step of a walk (the Python one drives), and on perturbed copies
of states recorded along it; torques must agree to 1e-9 and the logged internals (modes, steps,
stance side, forces) must agree too. Walking: the fast implementation walks on its own, as the
Python one does in its tests.
"""

from __future__ import annotations

import copy
import pickle
from dataclasses import fields

import mujoco
import numpy as np
import pytest
from bipedenv.controllers.fast_controllers import FastFiveLinkController, FastSevenLinkController
from bipedenv.controllers.five_link import FiveLinkParams
from bipedenv.controllers.fsm import FSMParams, Phase
from bipedenv.controllers.reference import (
    IMPLEMENTATIONS,
    ReferenceController,
    set_initial_state,
)
from bipedenv.controllers.seven_link import SevenLinkParams

from bipedenv.models import build_model
from bipedenv.physics import BipedPhysics
from bipedenv.terrain import thesis_terrain

TOL = 1e-9
ROBOTS = ("five_link", "seven_link")

# Parameter sets that take the kernels' other branches (friction cone on/off, stance preload).
VARIANTS = {
    "five_link": [None, FiveLinkParams(friction=None), FiveLinkParams(swing_clearance=0.0,
                                                                      rest_ramp_time=0.0)],
    "seven_link": [None, SevenLinkParams(friction=0.8, stance_preload=0.01)],
}


def _pair(model: mujoco.MjModel, robot: str, params: object) -> tuple[ReferenceController, ...]:
    return (ReferenceController(model, robot, params, implementation="python"),
            ReferenceController(model, robot, params, implementation="fast"))


def _assert_same_state(py: ReferenceController, fast: ReferenceController) -> None:
    a, b = py.state, fast.state
    for f in fields(a):
        if f.name == "legs":
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, float):
            assert vb == pytest.approx(va, abs=TOL), f.name
        else:
            assert va == vb, f.name
    for side, la in a.legs.items():
        lb = b.legs[side]
        for f in fields(la):
            va, vb = getattr(la, f.name), getattr(lb, f.name)
            if isinstance(va, float) and not isinstance(va, bool):
                # forces are O(1 kN): relative tolerance at the 1e-9 torque scale
                assert vb == pytest.approx(va, rel=TOL, abs=TOL), (side, f.name)
            else:
                assert va == vb, (side, f.name)


def _lockstep(robot: str, params: object, seconds: float, seed: int, terrain: object = None,
              push: float = 0.0) -> tuple[list[tuple[np.ndarray, np.ndarray, object, object]],
                                          float, float]:
    """Run the Python controller, calling the fast one on the same data at every step.

    ``push``: std (Nm) of random torques added to the Python controls, to wander off the
    nominal gait. Returns snapshots (qpos, qvel, copies of both controllers) every 50 steps,
    the largest torque difference and the distance walked."""
    biped = build_model(robot, terrain)  # type: ignore[arg-type]
    model = biped.model
    data = mujoco.MjData(model)
    set_initial_state(model, data, robot, np.random.default_rng(seed))
    py, fast = _pair(model, robot, params)
    rng = np.random.default_rng(seed + 100)
    x0 = float(data.qpos[0])
    worst = 0.0
    snaps = []
    for i in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step1(model, data)
        if i % 50 == 0:  # before the call: the state the call will see
            snaps.append((data.qpos.copy(), data.qvel.copy(), copy.deepcopy(py),
                          copy.deepcopy(fast)))
        a = py(model, data).copy()
        b = fast(model, data)
        worst = max(worst, float(np.max(np.abs(a - b))))
        modes = fast.leg_modes()  # from the kernel's buffers, before anything reads .state
        if i % 7 == 0:
            assert modes == py.leg_modes() == tuple(
                str(fast.state.legs[side].mode) for side in ("left", "right")), i
        if i % 97 == 0:
            _assert_same_state(py, fast)
        data.ctrl[:] = a + push * rng.standard_normal(model.nu)
        mujoco.mj_step2(model, data)
    _assert_same_state(py, fast)
    return snaps, worst, float(data.qpos[0]) - x0


@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_matches_python_along_a_walk(robot: str) -> None:
    for params in VARIANTS[robot]:
        _, worst, distance = _lockstep(robot, params, 3.0, seed=0)
        assert worst < TOL, (params, worst)
        assert distance > 1.0  # a walk, so every gait phase was visited


@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_matches_python_off_the_nominal_gait(robot: str) -> None:
    """Random torques on top of the controls and the thesis's rough patch, then perturbed
    copies of the recorded states (both controllers resumed from copies of their memory)."""
    snaps, worst, _ = _lockstep(robot, None, 2.0, seed=5, terrain=thesis_terrain(robot), push=5.0)
    assert worst < TOL
    model = build_model(robot, thesis_terrain(robot)).model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    checked = 0
    for qpos, qvel, py, fast in snaps:
        for _ in range(3):
            data.qpos[:] = qpos + 0.02 * rng.standard_normal(model.nq)
            data.qvel[:] = qvel + 0.5 * rng.standard_normal(model.nv)
            mujoco.mj_forward(model, data)
            py_copy, fast_copy = copy.deepcopy(py), copy.deepcopy(fast)
            a = py_copy(model, data)
            b = fast_copy(model, data)
            np.testing.assert_allclose(b, a, rtol=0.0, atol=TOL)
            _assert_same_state(py_copy, fast_copy)
            checked += 1
    assert checked >= 100


def _walk(robot: str, implementation: str, seconds: float, terrain: object = None,
          seed: int = 0) -> tuple[float, int]:
    biped = build_model(robot, terrain)  # type: ignore[arg-type]
    model = biped.model
    data = mujoco.MjData(model)
    physics = BipedPhysics(biped, data)
    controller = ReferenceController(model, robot, implementation=implementation)
    set_initial_state(model, data, robot, np.random.default_rng(seed))
    hip0 = physics.trunk_height()
    x0 = float(physics.hip_position()[0])
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data)
        assert np.all(ctrl >= lo) and np.all(ctrl <= hi)
        data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
        assert physics.non_foot_ground_contact() is None, f"fell at t = {data.time:.2f} s"
        assert physics.trunk_height() > 0.5 * hip0
    return float(physics.hip_position()[0]) - x0, controller.state.steps


@pytest.mark.parametrize(("robot", "min_distance"), [("five_link", 2.2), ("seven_link", 3.0)])
def test_fast_walks_five_seconds_on_flat_ground(robot: str, min_distance: float) -> None:
    # the thresholds of tests/test_five_link_controller.py and tests/test_seven_link_controller.py
    distance, steps = _walk(robot, "fast", 5.0)
    assert distance > min_distance
    assert steps >= 10


@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_walks_the_thesis_patch(robot: str) -> None:
    distance, steps = _walk(robot, "fast", 5.0, terrain=thesis_terrain(robot), seed=3)
    assert distance > 2.0
    assert steps >= 8


def test_switch_defaults_and_fallbacks() -> None:
    assert IMPLEMENTATIONS == ("fast", "python")
    model = build_model("five_link").model
    assert ReferenceController(model, "five_link").implementation == "fast"
    assert isinstance(ReferenceController(model, "five_link").impl, FastFiveLinkController)
    osc = ReferenceController(model, "five_link", mapping="osc")
    assert osc.implementation == "python"  # OSC is not compiled
    with pytest.raises(ValueError, match="valid choices"):
        ReferenceController(model, "five_link", implementation="cython")
    with pytest.raises(ValueError, match="'jt' mapping only"):
        FastFiveLinkController(model, mapping="osc")
    seven = build_model("seven_link").model
    assert isinstance(ReferenceController(seven, "seven_link").impl, FastSevenLinkController)
    with pytest.raises(ValueError, match="'jt' mapping only"):
        FastSevenLinkController(seven, mapping="osc")


@pytest.mark.parametrize("robot", ROBOTS)
def test_reset_copies_and_pickles_continue_identically(robot: str) -> None:
    model = build_model(robot).model
    data = mujoco.MjData(model)
    controller = ReferenceController(model, robot)
    set_initial_state(model, data, robot, np.random.default_rng(1))
    first = controller(model, data).copy()
    for _ in range(300):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controller(model, data)
        mujoco.mj_step2(model, data)
    clones = [copy.deepcopy(controller), pickle.loads(pickle.dumps(controller))]
    other = mujoco.MjData(model)
    for _ in range(200):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data).copy()
        mujoco.mj_copyData(other, model, data)
        for clone in clones:  # each clone binds to the data it is called with
            np.testing.assert_array_equal(clone(model, other), ctrl)
        data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
    assert controller.state.steps == clones[0].state.steps == clones[1].state.steps
    controller.reset()
    assert controller.state.steps == 0 and controller.state.stance is None
    set_initial_state(model, data, robot, np.random.default_rng(1))
    np.testing.assert_array_equal(controller(model, data), first)
    assert controller.state.stance is not None


def _pushed_landings(backward_steps: bool) -> tuple[int, float]:
    """3 s of the 7-link from the nominal gait, pushed backward with 42 N s at 1 s (the Python
    controller drives, the fast one is called on the same data): how many of the Python
    controller's touchdowns land with the ankle behind the hip, and the largest torque
    difference between the two."""
    params = SevenLinkParams(fsm=FSMParams(backward_steps=backward_steps))
    model = build_model("seven_link").model
    data = mujoco.MjData(model)
    set_initial_state(model, data, "seven_link", np.random.default_rng(0))
    py, fast = _pair(model, "seven_link", params)
    impl = py.impl
    trunk = model.body("trunk").id
    prev = [leg.phase for leg in impl.fsm.legs]
    behind, worst = 0, 0.0
    for i in range(int(round(3.0 / model.opt.timestep))):
        mujoco.mj_step1(model, data)
        a = py(model, data).copy()
        b = fast(model, data)
        worst = max(worst, float(np.max(np.abs(a - b))))
        hip_x = data.site_xpos[impl.hip_site, 0]
        for k, leg in enumerate(impl.fsm.legs):
            landed = prev[k] == Phase.SWING and leg.phase == Phase.LOADING
            behind += landed and impl.legs[k].leg.end_x < hip_x
            prev[k] = leg.phase
        if i % 97 == 0:
            _assert_same_state(py, fast)
        data.xfrc_applied[trunk, 0] = -210.0 if 1.0 <= data.time < 1.2 else 0.0
        data.ctrl[:] = a
        mujoco.mj_step2(model, data)
    _assert_same_state(py, fast)
    return behind, worst


def test_backward_steps_land_behind_the_hip_in_both_implementations() -> None:
    """``FSMParams.backward_steps``: after a large backward push the swing foot lands behind the
    hip (never by default: the ankle must be ahead of the hip), the fast kernel in step."""
    behind, worst = _pushed_landings(backward_steps=True)
    assert behind >= 1
    assert worst < TOL
    behind, worst = _pushed_landings(backward_steps=False)
    assert behind == 0
    assert worst < TOL
