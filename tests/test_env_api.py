"""Gymnasium API of the walking envs: registration, checkers, spaces, the documented layout,
rewards and bad input."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import bipedenv
from bipedenv.envs import BTSLIPWalkerEnv
from bipedenv.envs.reference import ACTION_MODES

IDS = tuple(bipedenv.ENV_IDS)
MODES = ACTION_MODES


def test_import_registers_every_id_with_a_time_limit() -> None:
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == bipedenv.EPISODE_STEPS[env_id]
        assert spec.max_episode_steps == (1000 if env_id.endswith("Push-v0")
                                          else bipedenv.MAX_EPISODE_STEPS)
        assert spec.namespace is None
    for wanted in ("BTSLIPWalker-v0", "BTSLIPWalker5Link-v0", "BTSLIPWalker7Link-v0",
                   "BTSLIPWalkerRough-v0"):
        assert wanted in IDS


def test_module_prefix_makes_the_env_without_importing_bipedenv() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'bipedenv' not in sys.modules\n"
        "env = gym.make('bipedenv:BTSLIPWalker-v0')\n"
        "print(type(env.unwrapped).__name__, env.unwrapped.robot, env.unwrapped.action_mode)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split() == ["BTSLIPWalkerEnv", "seven_link", "residual"]


def test_defaults_and_rates() -> None:
    env = gym.make("BTSLIPWalker-v0")
    base = env.unwrapped
    assert isinstance(base, BTSLIPWalkerEnv)
    assert (base.robot, base.action_mode, base.terrain.kind) == ("seven_link", "residual", "flat")
    assert base.model.opt.timestep == pytest.approx(0.001)
    assert base.frame_skip == 10 and base.dt == pytest.approx(0.01)
    assert base.metadata["render_fps"] == 100
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
    assert env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low))
    assert np.all(np.isfinite(env.observation_space.high))
    five = gym.make("BTSLIPWalker5Link-v0", frame_skip=5)
    assert five.action_space.shape == (4,) and five.unwrapped.metadata["render_fps"] == 200
    env.close()
    five.close()


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id: str, mode: str) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id, action_mode=mode)
        check_env(env.unwrapped)  # also renders every declared render mode
        sb3_check_env(env.unwrapped)
        env.close()
    assert [str(w.message) for w in caught] == []


def _documented_names(robot: str, mode: str, scan: int, with_x: bool,
                      in_loop: bool) -> list[str]:
    """Observation names from the docstring's table, filtered by its Present column (a
    comma-separated list: all of its conditions).

    ``{joint}`` rows repeat over the joints; a run of ``{side}`` rows of one kind (contacts,
    phases) repeats per side, all of the run for the left side, then for the right.
    """
    doc = BTSLIPWalkerEnv.__doc__ or ""
    section = doc.split("## Observation Space")[1].split("## Rewards")[0]
    rows = [line.strip() for line in section.splitlines() if line.strip().startswith("|")]
    header = [c.strip() for c in rows[0].strip("|").split("|")]
    assert header == ["Name", "Observation", "Unit", "Present"]
    env = gym.make("BTSLIPWalker-v0", robot=robot).unwrapped
    joints, sides = env.biped.info.actuated_joints, env.biped.info.sides
    env.close()
    present = {"always": True, robot: True, mode: True, "terrain_scan_points": scan > 0,
               "exclude_x_position=False": with_x, "reference_in_loop": in_loop}
    known = {*present, "seven_link", "five_link", *ACTION_MODES}
    names: list[str] = []
    run: list[str] = []
    run_kind = ""

    def flush() -> None:
        names.extend(r.replace("{side}", s) for s in sides for r in run)
        run.clear()

    for row in rows[2:]:
        name, _, unit, when = (c.strip() for c in row.strip("|").split("|"))
        assert unit, f"row {name} has no unit"
        # "a or b": either alternative; each alternative a comma-separated list (all of it)
        alternatives = [[c.strip() for c in alt.split(",")] for alt in when.split(" or ")]
        assert all(set(alt) <= known for alt in alternatives), when
        if not any(all(present.get(c, False) for c in alt) for alt in alternatives):
            continue
        kind = "contact" if name.endswith("_contact") else "phase"
        if not name.startswith("{side}") or kind != run_kind:
            flush()
            run_kind = kind if name.startswith("{side}") else ""
        if name.startswith("{side}"):
            run.append(name)
        elif "{joint}" in name:
            names.extend(name.replace("{joint}", j) for j in joints)
        elif "{i}" in name:
            names.extend(name.replace("{i}", str(i)) for i in range(scan))
        else:
            names.append(name)
    flush()
    return names


@pytest.mark.parametrize("robot", ["seven_link", "five_link"])
@pytest.mark.parametrize(("mode", "in_loop"),
                         [("torque", None), ("torque", True), ("residual", None),
                          ("command", None)])
@pytest.mark.parametrize(("scan", "with_x"), [(0, False), (3, True)])
def test_observation_table_in_the_docstring_matches_the_code(
    robot: str, mode: str, in_loop: bool | None, scan: int, with_x: bool
) -> None:
    env = gym.make("BTSLIPWalker-v0", robot=robot, action_mode=mode, terrain_scan_points=scan,
                   exclude_x_position=not with_x, reference_in_loop=in_loop)
    obs, _ = env.reset(seed=0)
    # The documented default: the reference is in the loop in residual mode only.
    expected = _documented_names(robot, mode, scan, with_x,
                                 in_loop=mode != "torque" if in_loop is None else in_loop)
    assert list(env.unwrapped.observation_names) == expected
    assert obs.shape == env.observation_space.shape == (len(expected),)
    env.close()


def test_observation_reads_the_named_quantities() -> None:
    env = gym.make("BTSLIPWalker-v0", exclude_x_position=False)
    obs, _ = env.reset(seed=3)
    obs, *_ = env.step(env.action_space.sample())
    base = env.unwrapped
    named = dict(zip(base.observation_names, obs.tolist(), strict=True))
    phys = base.physics
    assert named["x_position"] == pytest.approx(phys.hip_x, abs=1e-6)
    assert named["trunk_pitch"] == pytest.approx(phys.pitch, abs=1e-6)
    assert named["trunk_height"] == pytest.approx(phys.trunk_height(), abs=1e-6)
    assert named["left_knee_angle"] == pytest.approx(base.data.joint("left_knee").qpos[0], abs=1e-6)
    assert named["right_ankle_velocity"] == pytest.approx(
        base.data.joint("right_ankle").qvel[0], abs=1e-5)
    for side in ("left", "right"):  # exactly one phase per leg
        assert sum(v for k, v in named.items() if k.startswith(f"{side}_phase_")) == 1.0
    assert np.allclose(obs[-6:], base.normalized_reference(), atol=1e-6)
    env.close()


@pytest.mark.parametrize("mode", MODES)
def test_reward_is_the_exact_sum_of_its_terms(mode: str) -> None:
    env = gym.make("BTSLIPWalker5Link-v0", action_mode=mode, target_speed=0.8,
                   ctrl_cost_weight=0.3, residual_cost_weight=0.2, fall_penalty=7.0,
                   action_rate_cost_weight=0.05)
    _, info = env.reset(seed=1)
    base = env.unwrapped
    limit = base.model.actuator_ctrlrange[:, 1]
    env.action_space.seed(0)
    previous = np.zeros(env.action_space.shape)
    for _ in range(30):
        x_before = info["x_position"]
        action = env.action_space.sample()
        _, reward, terminated, truncated, info = env.step(action)
        terms = [info[k] for k in ("reward_forward", "reward_alive", "reward_ctrl",
                                   "reward_residual", "reward_fall", "reward_action_rate")]
        assert reward == terms[0] + terms[1] + terms[2] + terms[3] + (terms[4] + terms[5])
        assert info["reward_fall"] == (-7.0 if terminated else 0.0)
        assert info["reward_action_rate"] == pytest.approx(
            -0.05 * np.mean(np.square(action - previous, dtype=np.float64)), rel=1e-6)
        previous = action
        # each term from its documented formula, recomputed from the step's own numbers
        speed = (info["x_position"] - x_before) / base.dt
        assert info["reward_forward"] == pytest.approx(math.exp(-((speed - 0.8) / 0.25) ** 2),
                                                       rel=1e-9)
        assert info["reward_alive"] == (0.0 if terminated else 1.0)
        torques = action * limit if mode == "torque" else base._applied
        assert info["reward_ctrl"] == pytest.approx(-0.3 * np.mean((torques / limit) ** 2),
                                                    rel=1e-9)
        residual = -0.2 * np.mean(np.square(action, dtype=np.float64))
        assert info["reward_residual"] == pytest.approx(residual if mode != "torque" else 0.0,
                                                        rel=1e-6)
        if terminated or truncated:
            break
    env.close()


def test_info_carries_the_documented_keys() -> None:
    env = gym.make("BTSLIPWalker-v0")
    _, info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(np.zeros(6))
    keys = {"time", "x_position", "x_velocity", "com", "com_velocity", "grf", "foot_contacts",
            "phases", "reference_torques", "push_active", "push_force", "fall", "sim_unstable"}
    assert keys <= set(info) and keys <= set(step_info)
    assert step_info["grf"].shape == (2, 2) and step_info["grf"][:, 1].sum() > 100.0
    assert len(step_info["phases"]) == 2 and step_info["fall"] == ""
    env.close()


def test_zero_noise_standing_start_is_the_model_pose() -> None:
    env = gym.make("BTSLIPWalker5Link-v0", initial_state="standing", reset_noise_scale=0.0)
    env.reset(seed=0)
    base = env.unwrapped
    assert np.array_equal(base.data.qpos, base.init_qpos)
    assert np.array_equal(base.data.qvel, base.init_qvel)
    obs, _ = env.reset(seed=1)
    assert np.array_equal(base.data.qpos, base.init_qpos)
    # Straight legs, feet on flat ground: the hip stands a leg length (+ foot radius) high.
    named = dict(zip(base.observation_names, obs.tolist(), strict=True))
    assert named["trunk_height"] == pytest.approx(0.39, abs=1e-6)
    assert named["left_phase_stance"] + named["right_phase_stance"] == 1.0
    assert np.array_equal(base.physics.hip_position(), [0.0, 0.39])
    env.close()


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.full(6, np.nan), "NaN or inf"),
        (np.array([0, 0, 0, np.inf, 0, 0]), "NaN or inf"),
        (np.zeros(5), r"shape \(5,\)"),
        (np.zeros((1, 6)), r"shape \(1, 6\)"),
        ("left", "numeric"),
    ],
)
def test_bad_actions_raise_naming_the_problem(action: object, match: str) -> None:
    env = gym.make("BTSLIPWalker-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    env.close()


def test_out_of_range_actions_are_clipped() -> None:
    runs = []
    wild = np.array([0.3, -4.0, 9.0, -0.2])
    for action in (wild, np.clip(wild, -1.0, 1.0)):
        env = gym.make("BTSLIPWalker5Link-v0", action_mode="torque")
        env.reset(seed=4)
        runs.append([env.step(action)[0] for _ in range(5)])
        env.close()
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))
    assert not np.array_equal(runs[0][0], runs[0][4])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"robot": "six_link"}, r"six_link.*seven_link.*five_link"),
        ({"action_mode": "position"}, r"position.*torque.*residual"),
        ({"terrain": "ice"}, r"ice.*flat"),
        ({"terrain": "rough", "terrain_kwargs": {"height": 1.0}}, r"height.*amplitude"),
        ({"initial_state": "lying"}, r"lying.*gait.*standing"),
        ({"render_mode": "ascii"}, r"ascii.*rgb_array"),
        ({"frame_skip": 0}, "frame_skip"),
        ({"residual_scale": -1.0}, "residual_scale"),
        ({"mapping": "pd"}, r"pd.*jt.*osc"),
        ({"friction_range": (0.5, 0.1)}, "friction_range"),
        ({"pushes": [{"time": 1.0, "force": (1, 2), "when": 3}]}, r"when.*time"),
        ({"push_body": "head"}, r"head.*trunk"),
        ({"camera_name": "side"}, r"side.*track"),
        ({"terrain": 3}, "terrain must be"),
        ({"reference_in_loop": False}, r"reference_in_loop=False.*torque"),
        ({"action_mode": "torque", "reference_in_loop": "yes"},
         r"reference_in_loop must be None, True or False, got 'yes'"),
    ],
)
def test_bad_arguments_raise_listing_the_choices(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BTSLIPWalkerEnv(**kwargs)


def test_headless_import_picks_an_offscreen_gl_backend_unless_one_is_set() -> None:
    import ctypes.util
    import os

    code = "import os, bipedenv; print(os.environ.get('MUJOCO_GL'))"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True, env=env)
    assert out.stdout.strip() == ("egl" if ctypes.util.find_library("EGL") else "osmesa")
    chosen = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, check=True, env={**env, "MUJOCO_GL": "glfw"})
    assert chosen.stdout.strip() == "glfw"
