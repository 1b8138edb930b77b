"""The 5-link reference controller: parameters, start state, logging, and a short walk."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from bipedenv.controllers.five_link import FiveLinkController, FiveLinkParams, set_initial_state
from bipedenv.controllers.reference import ReferenceController, default_params
from bipedenv.controllers.reference import set_initial_state as reference_initial_state

from bipedenv.models import build_model
from bipedenv.physics import BipedPhysics

# 5 s from seed 0 at the default gait's ~0.55 m/s covers ~2.8 m; a stall or fall covers < 1 m.
WALK_SECONDS = 5.0
WALK_MIN_DISTANCE = 2.2


@pytest.fixture(scope="module")
def biped():  # type: ignore[no-untyped-def]
    return build_model("five_link")


def test_params_defaults_and_validation() -> None:
    p = FiveLinkParams()
    # thesis Table 3.2 where it walks (mu: 0.5 in the thesis, see docs/thesis-notes.md)
    assert (p.k, p.k_d, p.rest_length, p.c, p.d) == (7500.0, 100.0, 0.37, 10.0, 1.0)
    with pytest.raises(ValueError, match="k must"):
        FiveLinkParams(k=-1.0)
    with pytest.raises(ValueError, match="mu"):
        FiveLinkParams(mu=1.5)
    with pytest.raises(ValueError, match="debounce_steps"):
        FiveLinkParams(debounce_steps=0)
    with pytest.raises(ValueError, match="friction"):
        FiveLinkParams(friction=0.0)
    with pytest.raises(ValueError, match="swing_clearance"):
        FiveLinkParams(swing_clearance=-0.1)
    with pytest.raises(AttributeError):
        p.k = 1.0  # type: ignore[misc]


def test_reference_front_rejects_bad_input(biped) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="valid choices"):
        ReferenceController(biped.model, "six_link")
    with pytest.raises(ValueError, match="valid choices"):
        ReferenceController(biped.model, "five_link", mapping="pd")
    with pytest.raises(ValueError, match="FiveLinkParams"):
        FiveLinkController(biped.model, params="stiff")  # type: ignore[arg-type]
    assert isinstance(default_params("five_link"), FiveLinkParams)


def test_initial_state_is_mid_stride_and_seeded(biped) -> None:  # type: ignore[no-untyped-def]
    model = biped.model
    data = mujoco.MjData(model)
    stance = set_initial_state(model, data, np.random.default_rng(7))
    foot = model.site(f"{stance}_foot").id
    radius = float(model.geom(f"{stance}_foot").size[0])
    assert data.site_xpos[foot][2] == pytest.approx(radius, abs=1e-9)  # resting on z = 0
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, foot)
    np.testing.assert_allclose(jac @ data.qvel, 0.0, atol=1e-9)  # the stance foot is still
    swing = "right" if stance == "left" else "left"
    assert data.site(f"{swing}_foot").xpos[2] > radius  # the swing foot is off the ground
    assert 0.5 <= data.qvel[model.joint("rootx").dofadr[0]] <= 0.9
    again = mujoco.MjData(model)
    assert reference_initial_state(model, again, "five_link", np.random.default_rng(7)) == stance
    np.testing.assert_array_equal(data.qpos, again.qpos)
    np.testing.assert_array_equal(data.qvel, again.qvel)
    with pytest.raises(ValueError, match="stance side"):
        set_initial_state(model, data, np.random.default_rng(0), stance="middle")


def _walk(biped, mapping: str, seconds: float,  # type: ignore[no-untyped-def]
          implementation: str = "python"):
    model = biped.model
    data = mujoco.MjData(model)
    physics = BipedPhysics(biped, data)
    controller = ReferenceController(model, "five_link", mapping=mapping,
                                     implementation=implementation)
    set_initial_state(model, data, np.random.default_rng(0))
    controller.reset()
    hip = model.site("hip").id
    x0 = float(data.site_xpos[hip][0])
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data)
        assert np.all(ctrl >= lo) and np.all(ctrl <= hi)
        data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
        assert physics.non_foot_ground_contact() is None
        assert data.site_xpos[hip][2] > 0.25, f"hip down at t = {data.time:.2f} s"
    return controller, float(data.site_xpos[hip][0]) - x0


@pytest.mark.parametrize("implementation", ["python", "fast"])
def test_five_second_walk_on_flat_ground(biped, implementation: str  # type: ignore[no-untyped-def]
                                         ) -> None:
    controller, distance = _walk(biped, "jt", WALK_SECONDS, implementation)
    assert distance > WALK_MIN_DISTANCE
    state = controller.state
    assert state.steps >= 10
    assert state.stance in ("left", "right")
    assert {leg.mode for leg in state.legs.values()} <= {"stance", "trailing", "swing"}
    assert state.legs[state.stance].mode in ("stance", "trailing")
    assert -0.2 < state.pitch < 0.0  # leaning forward about the -0.09 rad target
    assert math.pi / 2 < state.touchdown_angle < math.pi  # the next foot lands ahead


def test_osc_walks_too(biped) -> None:  # type: ignore[no-untyped-def]
    _, distance = _walk(biped, "osc", 3.0)
    assert distance > 0.6 * WALK_MIN_DISTANCE


def test_reset_restarts_the_gait(biped) -> None:  # type: ignore[no-untyped-def]
    model = biped.model
    data = mujoco.MjData(model)
    controller = FiveLinkController(model)
    set_initial_state(model, data, np.random.default_rng(1), stance="left")
    first = controller(model, data).copy()
    for _ in range(300):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controller(model, data)
        mujoco.mj_step2(model, data)
    controller.reset()
    assert controller.state.steps == 0 and controller.state.stance is None
    set_initial_state(model, data, np.random.default_rng(1), stance="left")
    np.testing.assert_array_equal(controller(model, data), first)
    assert controller.state.stance == "left"
