"""The compiled robots hold the thesis's tables, are planar, named, and rest on every terrain."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bipedenv.models import ROBOTS, BipedModel, build_model, build_spec, robot_info
from bipedenv.physics import BipedPhysics
from bipedenv.terrain import Flat, Rough, Slope, Steps, Terrain, ThesisSine, sample

# SPEC §2 / §3 (thesis Tables): mass kg, length m, pitch inertia kg m^2, CoM from proximal joint m.
FIVE_LINK = {
    "trunk": (12.5, 0.42, 0.23, 0.21),
    "femur": (0.7, 0.19, 0.0045, 0.13),
    "shin": (0.7, 0.19, 0.0045, 0.13),
}
# The 7-link table gives no CoM offsets: each CoM is at mid-link (the foot: mid heel-to-toe).
SEVEN_LINK = {
    "trunk": (27.13, 0.5, 0.58, 0.25),
    "femur": (3.94, 0.28, 0.014, 0.14),
    "shin": (2.38, 0.28, 0.03, 0.14),
    "foot": (2.86, 0.125, 0.01, None),
}
TABLES = {"five_link": FIVE_LINK, "seven_link": SEVEN_LINK}
TOTAL_MASS = {"five_link": 15.3, "seven_link": 45.49}
TERRAINS: list[Terrain] = [
    Flat(),
    ThesisSine(amplitude=0.05),
    Rough(amplitude=0.04, seed=1),
    Steps(height=0.04, length=0.5),
    Slope(degrees=5.0),
]


def _bodies(link: str) -> list[str]:
    return ["trunk"] if link == "trunk" else [f"left_{link}", f"right_{link}"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_masses_inertias_and_com_match_thesis_tables(robot: str) -> None:
    model = build_model(robot).model
    for link, (mass, _length, inertia, com) in TABLES[robot].items():
        for body in _bodies(link):
            b = model.body(body)
            assert b.mass[0] == pytest.approx(mass, abs=1e-6)
            assert b.inertia[1] == pytest.approx(inertia, abs=1e-6)  # pitch axis is y
            if com is not None:
                assert abs(b.ipos[2]) == pytest.approx(com, abs=1e-6)
    assert model.body("trunk").subtreemass[0] == pytest.approx(TOTAL_MASS[robot], abs=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)
def test_link_lengths_match_thesis_tables(robot: str) -> None:
    model = build_model(robot).model
    table = TABLES[robot]
    # Distal joints sit one link length below the proximal one.
    assert abs(model.body("left_shin").pos[2]) == pytest.approx(table["femur"][1], abs=1e-6)
    if robot == "seven_link":
        assert abs(model.body("left_foot").pos[2]) == pytest.approx(table["shin"][1], abs=1e-6)
        heel = model.site("left_heel").pos
        toe = model.site("left_toe").pos
        assert toe[0] - heel[0] == pytest.approx(table["foot"][1], abs=1e-6)
    else:
        assert abs(model.site("left_foot").pos[2]) == pytest.approx(table["shin"][1], abs=1e-6)
    # The trunk capsule reaches the trunk's length above the hip.
    trunk_geom = model.geom("trunk")
    top = trunk_geom.pos[2] + trunk_geom.size[1]
    assert top == pytest.approx(table["trunk"][1], abs=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)
def test_everything_is_named_and_actuators_follow_joints(robot: str) -> None:
    model = build_model(robot).model
    info = robot_info(robot)
    kinds = [
        (model.nbody, mujoco.mjtObj.mjOBJ_BODY),
        (model.njnt, mujoco.mjtObj.mjOBJ_JOINT),
        (model.nu, mujoco.mjtObj.mjOBJ_ACTUATOR),
        (model.ngeom, mujoco.mjtObj.mjOBJ_GEOM),
        (model.nsite, mujoco.mjtObj.mjOBJ_SITE),
    ]
    for count, obj in kinds:
        for i in range(1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0, count):  # body 0 is world
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {obj} {i}"
    actuated = [model.actuator(i).name for i in range(model.nu)]
    assert actuated == list(info.actuated_joints)
    for name in actuated:
        act = model.actuator(name)
        assert model.joint(int(act.trnid[0])).name == name
        assert act.ctrlrange[0] == -act.ctrlrange[1] > -1e9
        assert model.joint(name).damping[0] > 0
    assert model.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    for geom in info.foot_geoms:
        assert model.geom(geom).type == mujoco.mjtGeom.mjGEOM_SPHERE
    assert model.opt.timestep <= 1e-3


@pytest.mark.parametrize("robot", ROBOTS)
def test_planar_under_random_torques(robot: str) -> None:
    biped = build_model(robot)
    model = biped.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lim = model.actuator_ctrlrange[:, 1]
    for _ in range(1000):
        data.ctrl[:] = rng.uniform(-1, 1, model.nu) * lim
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    # Out-of-plane position and rotations: every body's y and its roll/yaw stay zero.
    assert np.abs(data.xpos[1:, 1]).max() < 1e-9
    for b in range(1, model.nbody):
        rot = data.xmat[b].reshape(3, 3)
        assert abs(rot[1, 1] - 1.0) < 1e-9  # y axis stays the y axis: rotations about y only


def _throw_point_foot(terrain: Terrain, xs: np.ndarray) -> float:
    """Deepest penetration of the 5-link's foot sphere thrown at 1.5 m/s onto ``terrain``.

    A free body carrying a copy of the foot geom (same radius and contact parameters) and the
    shin's mass is added to the scene; the robot itself stands aside.
    """
    profile = sample(terrain)
    spec = build_spec("five_link", profile)
    reference = build_model("five_link", terrain).model
    foot = reference.geom("left_foot")
    mass = float(reference.body("left_shin").mass[0])
    ball = spec.worldbody.add_body(
        name="probe", pos=[-1.5, 0, 1.0], mass=mass, inertia=[1e-4, 1e-4, 1e-4],
        explicitinertial=True,
    )
    ball.add_freejoint()
    ball.add_geom(
        name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[float(foot.size[0]), 0, 0],
        contype=0, conaffinity=1, priority=int(foot.priority[0]),
        solref=foot.solref.tolist(), solimp=foot.solimp.tolist(),
    )
    biped = BipedModel(robot_info("five_link"), spec.compile(), profile, 1.0)
    biped.set_terrain(terrain)
    model = biped.model
    data = mujoco.MjData(model)
    qadr = int(model.joint(model.body("probe").jntadr[0]).qposadr[0])
    vadr = int(model.joint(model.body("probe").jntadr[0]).dofadr[0])
    radius = float(foot.size[0])
    worst = 0.0
    for x in xs:
        mujoco.mj_resetData(model, data)
        data.qpos[qadr: qadr + 3] = [x, 0.0, biped.height_at(x) + radius + 0.02]
        data.qvel[vadr: vadr + 3] = [0.5, 0.0, -math.sqrt(1.5**2 - 0.5**2)]  # 1.5 m/s
        for _ in range(150):
            mujoco.mj_step(model, data)
            bottom = data.qpos[qadr + 2] - radius
            worst = max(worst, biped.height_at(data.qpos[qadr]) - bottom)
    return worst


@pytest.mark.parametrize("terrain", TERRAINS, ids=lambda t: t.kind)
def test_point_foot_thrown_onto_terrain_does_not_sink(terrain: Terrain) -> None:
    xs = np.random.default_rng(7).uniform(1.5, 8.0, 50)
    assert _throw_point_foot(terrain, xs) < 0.005


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("terrain", TERRAINS, ids=lambda t: t.kind)
def test_robot_dropped_with_zero_torque_comes_to_rest(robot: str, terrain: Terrain) -> None:
    biped = build_model(robot, terrain)
    model = biped.model
    data = mujoco.MjData(model)
    physics = BipedPhysics(biped, data)
    x0 = 3.0
    data.qpos[physics.qpos_x] = x0
    # Drop from 5 cm above the highest ground under the robot's reach.
    ground = float(np.max(biped.height_at(np.linspace(x0 - 0.4, x0 + 0.4, 81))))
    data.qpos[physics.qpos_z] += ground + 0.05
    worst = 0.0
    for step in range(10000):
        mujoco.mj_step(model, data)
        worst = max(worst, physics.max_penetration())
        if step > 1000 and np.abs(data.qvel).max() < 0.01:
            break
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    assert data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number == 0
    assert worst < 0.005
    assert np.abs(data.qvel).max() < 0.01, "did not come to rest in 10 s"
    mujoco.mj_forward(model, data)
    assert physics.trunk_height() == pytest.approx(physics.hip_z - biped.height_at(physics.hip_x))


def test_friction_is_a_parameter_and_bad_values_are_rejected() -> None:
    biped = build_model("five_link", friction=0.8)
    assert biped.model.geom("terrain").friction[0] == pytest.approx(0.8)
    assert biped.model.geom("terrain").priority > 0  # the terrain's friction decides contacts
    with pytest.raises(ValueError, match="friction"):
        build_model("five_link", friction=-1.0)
    with pytest.raises(ValueError, match="five_link"):
        build_model("six_link")


def test_foot_forces_carry_the_weight_standing() -> None:
    biped = build_model("seven_link")
    model, data = biped.model, mujoco.MjData(biped.model)
    physics = BipedPhysics(biped, data)
    # Hold the joints with stiff PD so the robot stands; the feet then carry its weight.
    q0 = physics.joint_angles()
    for _ in range(1500):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = -400 * (physics.joint_angles() - q0) - 20 * physics.joint_velocities()
        mujoco.mj_step2(model, data)
    mujoco.mj_forward(model, data)
    grf = physics.foot_forces()
    assert grf[:, 1].sum() == pytest.approx(physics.total_mass * 9.81, rel=0.02)
    assert physics.foot_contacts().all()
    assert physics.non_foot_ground_contact() is None


@pytest.mark.parametrize("robot", ROBOTS)
def test_contact_scan_matches_mujocos_contacts_and_body_forces(robot: str) -> None:
    """The env's contact scan against quantities it does not compute: its flags and first
    non-foot geom against a loop over MuJoCo's contact objects, its per-geom forces (summed
    per foot body) against the body's external force from ``mj_rnePostConstraint``, while a
    limp robot falls onto rough ground (feet, then shins or trunk touching)."""
    biped = build_model(robot, terrain=Rough(amplitude=0.03, seed=4, start=-1.0))
    model, data = biped.model, mujoco.MjData(biped.model)
    physics = BipedPhysics(biped, data)
    names = list(biped.info.foot_geoms)
    terrain = model.geom("terrain").id
    bodies = [int(model.geom(n).bodyid[0]) for n in names]
    rng = np.random.default_rng(0)
    seen_foot = seen_other = seen_force = 0
    for step in range(3000):
        data.ctrl[:] = rng.uniform(-0.3, 0.3, model.nu) * model.actuator_ctrlrange[:, 1]
        mujoco.mj_step(model, data)
        if step % 10:
            continue
        scan, flags_only = physics.scan_contacts(), physics.scan_contacts(forces=False)
        touching = [int(c.geom2 if c.geom1 == terrain else c.geom1)
                    for c in (data.contact[i] for i in range(data.ncon))
                    if terrain in (c.geom1, c.geom2)]
        flags = [model.geom(n).id in touching for n in names]
        others = [model.geom(g).name for g in touching if model.geom(g).name not in names]
        assert scan.foot_contacts.tolist() == flags
        assert scan.non_foot_geom == (others[0] if others else None)
        assert flags_only.foot_contacts.tolist() == flags
        assert not flags_only.foot_forces.any()
        # Bodies whose every terrain contact is a foot geom: their contact force is the sum
        # of their foot geoms' GRFs (the 5-link's shin shares its body with the foot).
        touching_bodies = {int(model.geom_bodyid[g]) for g in touching
                           if model.geom(g).name not in names}
        mujoco.mj_rnePostConstraint(model, data)
        for body in set(bodies) - touching_bodies:
            mine = [k for k, b in enumerate(bodies) if b == body]
            expected = data.cfrc_ext[body, [3, 5]]
            np.testing.assert_allclose(scan.foot_forces[mine].sum(axis=0), expected,
                                       rtol=1e-6, atol=1e-6)
            seen_force += bool(np.abs(expected).max() > 1.0)
        seen_foot += any(flags)
        seen_other += bool(others)
    # both kinds of contact, and loaded feet, were exercised
    assert seen_foot > 10 and seen_other > 10 and seen_force > 10
