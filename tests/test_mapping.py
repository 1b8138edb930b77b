"""Virtual-leg polar Jacobians (against finite differences) and the JT / OSC mappings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from bipedenv.controllers.legs import VirtualLeg
from bipedenv.controllers.mapping import OperationalSpaceMapping, check_mapping

from bipedenv.models import build_model, build_spec
from bipedenv.terrain import Flat, sample

SIDES = ("left", "right")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model("five_link").model


def _legs(model: mujoco.MjModel) -> list[VirtualLeg]:
    return [VirtualLeg(model, "hip", f"{s}_foot", [f"{s}_hip", f"{s}_knee"]) for s in SIDES]


def _random_state(model: mujoco.MjModel, rng: np.random.Generator, lift: float = 0.0
                  ) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[model.joint("rootz").qposadr[0]] = lift
    data.qpos[model.joint("rooty").qposadr[0]] = rng.uniform(-0.3, 0.3)
    for s in SIDES:
        data.qpos[model.joint(f"{s}_hip").qposadr[0]] = rng.uniform(-0.6, 0.8)
        data.qpos[model.joint(f"{s}_knee").qposadr[0]] = rng.uniform(-1.5, -0.1)
    data.qvel[:] = rng.normal(size=model.nv)
    mujoco.mj_forward(model, data)
    return data


def test_polar_jacobian_matches_finite_differences(model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(0)
    eps = 1e-7
    for _ in range(5):
        data = _random_state(model, rng)
        for leg in _legs(model):
            leg.update(model, data)
            jac = leg.polar_jacobian()
            fd = np.zeros_like(jac)
            probe = mujoco.MjData(model)
            for i in range(model.nv):
                probe.qpos[:] = data.qpos
                dq = np.zeros(model.nv)
                dq[i] = eps
                mujoco.mj_integratePos(model, probe.qpos, dq, 1.0)
                mujoco.mj_kinematics(model, probe)
                probe.qvel[:] = 0.0
                moved = VirtualLeg(model, "hip", leg.end_name, leg.joint_names)
                moved.update(model, probe)
                fd[0, i] = (moved.length - leg.length) / eps
                fd[1, i] = (moved.angle - leg.angle) / eps
            np.testing.assert_allclose(jac, fd, atol=1e-5)
            # the rates are the Jacobian times qvel
            assert leg.length_rate == pytest.approx(jac[0] @ data.qvel, abs=1e-12)
            assert leg.angle_rate == pytest.approx(jac[1] @ data.qvel, abs=1e-12)


def test_joint_torques_are_polar_jacobian_transpose(model: mujoco.MjModel) -> None:
    data = _random_state(model, np.random.default_rng(1))
    for leg in _legs(model):
        leg.update(model, data)
        radial, tau_alpha = 120.0, -7.5
        expected = leg.polar_jacobian().T @ np.array([radial, tau_alpha])
        np.testing.assert_allclose(leg.joint_torques(radial, tau_alpha),
                                   expected[leg.joint_dofs], rtol=1e-12, atol=1e-12)
        # and the same as the Cartesian J^T of that force on the hip
        e_r = np.array([leg.dx, leg.dz]) / leg.length
        e_t = np.array([-e_r[1], e_r[0]])
        force = radial * e_r + tau_alpha / leg.length * e_t
        cart = leg.cartesian_jacobian().T @ force
        np.testing.assert_allclose(cart, expected, atol=1e-12)


def _osc_setup(model: mujoco.MjModel) -> tuple[OperationalSpaceMapping, list[int]]:
    act_dofs = [int(model.joint(f"{s}_{j}").dofadr[0]) for s in SIDES for j in ("hip", "knee")]
    return OperationalSpaceMapping(model, act_dofs), act_dofs


def _foot_jacobian(model: mujoco.MjModel, data: mujoco.MjData, side: str) -> np.ndarray:
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, model.site(f"{side}_foot").id)
    return jac[[0, 2]]


def test_osc_torques_vanish_on_the_root(model: mujoco.MjModel) -> None:
    osc, act_dofs = _osc_setup(model)
    root = [d for d in range(model.nv) if d not in act_dofs]
    rng = np.random.default_rng(2)
    for constrained in ((), ("left",), ("left", "right")):
        data = _random_state(model, rng)
        legs = _legs(model)
        for leg in legs:
            leg.update(model, data)
        jac = np.vstack([leg.cartesian_jacobian() for leg in legs])
        force = rng.normal(scale=50.0, size=4)
        jc = (np.vstack([_foot_jacobian(model, data, s) for s in constrained])
              if constrained else None)
        tau = osc.generalized_forces(model, data, jac, force, jc)
        assert np.abs(tau[root]).max() < 1e-8 * max(1.0, np.abs(tau).max())
        assert np.abs(tau[act_dofs]).max() > 1e-3  # and it does something


def _task_acceleration(model: mujoco.MjModel, data: mujoco.MjData, jac: np.ndarray,
                       ctrl: np.ndarray | None, applied: np.ndarray | None) -> np.ndarray:
    probe = mujoco.MjData(model)
    probe.qpos[:] = data.qpos
    probe.qvel[:] = data.qvel
    probe.ctrl[:] = 0.0 if ctrl is None else ctrl
    if applied is not None:
        probe.qfrc_applied[:] = applied
    mujoco.mj_forward(model, probe)
    return jac @ probe.qacc


def test_osc_realises_the_commanded_swing_force_in_flight(model: mujoco.MjModel) -> None:
    """Applying the OSC torques through the motors gives the task accelerations that the
    commanded leg forces would give if applied directly (``J^T F`` on every dof)."""
    osc, act_dofs = _osc_setup(model)
    rng = np.random.default_rng(4)
    data = _random_state(model, rng, lift=1.0)  # 1 m up: no contacts
    assert data.ncon == 0
    legs = _legs(model)
    for leg in legs:
        leg.update(model, data)
    jac = np.vstack([leg.cartesian_jacobian() for leg in legs])
    force = np.array([15.0, -40.0, -20.0, 30.0])
    tau = osc.actuator_torques(model, data, jac, force)
    ctrl = np.zeros(model.nu)
    for a in range(model.nu):
        dof = int(model.jnt_dofadr[model.actuator_trnid[a, 0]])
        ctrl[a] = tau[act_dofs.index(dof)]
    assert np.all(np.abs(ctrl) < model.actuator_ctrlrange[:, 1])  # no clipping in this check
    got = _task_acceleration(model, data, jac, ctrl, None)
    want = _task_acceleration(model, data, jac, None, jac.T @ force)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)
    # plain J^T on the joints alone does not: the root's share is missing
    jt_only = np.zeros(model.nu)
    full = jac.T @ force
    for a in range(model.nu):
        jt_only[a] = full[int(model.jnt_dofadr[model.actuator_trnid[a, 0]])]
    other = _task_acceleration(model, data, jac, jt_only, None)
    assert np.abs(other - want).max() > 1e-2


def test_osc_swing_force_with_the_stance_foot_held(model: mujoco.MjModel) -> None:
    """With the stance foot welded to the world (an equality constraint, solved stiffly), the
    swing-leg task acceleration from the OSC torques matches the commanded force's."""
    spec = build_spec("five_link", sample(Flat()))
    eq = spec.add_equality()
    eq.type = mujoco.mjtEq.mjEQ_CONNECT
    eq.objtype = mujoco.mjtObj.mjOBJ_SITE
    eq.name1 = "left_foot"
    eq.name2 = "left_foot_anchor"
    eq.solref = [0.0005, 1.0]
    eq.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]
    anchor = spec.worldbody.add_site()
    anchor.name = "left_foot_anchor"
    held = spec.compile()
    held.opt.tolerance = 1e-12
    rng = np.random.default_rng(5)
    data = _random_state(held, rng, lift=1.0)
    held.site("left_foot_anchor").pos[:] = data.site("left_foot").xpos
    data.qvel[:] = 0.0  # the anchor holds the foot still: start from rest
    mujoco.mj_forward(held, data)
    osc, act_dofs = _osc_setup(held)
    legs = _legs(held)
    for leg in legs:
        leg.update(held, data)
    jac = np.vstack([leg.cartesian_jacobian() for leg in legs])
    force = np.array([0.0, 140.0, -20.0, 30.0])  # support the body, push the swing foot
    jc = _foot_jacobian(held, data, "left")
    tau = osc.actuator_torques(held, data, jac, force, jc)
    ctrl = np.zeros(held.nu)
    for a in range(held.nu):
        ctrl[a] = tau[act_dofs.index(int(held.jnt_dofadr[held.actuator_trnid[a, 0]]))]
    got = _task_acceleration(held, data, jac, ctrl, None)
    want = _task_acceleration(held, data, jac, None, jac.T @ force)
    assert np.abs(want[2:]).max() > 1.0  # a real acceleration, not two zeros
    np.testing.assert_allclose(got[2:], want[2:], rtol=0.02, atol=0.05)


def test_check_mapping() -> None:
    assert check_mapping("jt") == "jt"
    with pytest.raises(ValueError, match="valid choices"):
        check_mapping("pd")
