"""The reference benchmark (baselines/benchmark_reference.py) on the one episode runner: its
trajectory is the raw controller loop's bit for bit, its metrics come from the runner's
recordings, and its fall rule and episode end are those of `bipedenv eval` and `bench`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from bipedenv.controllers.pushes import Push
from bipedenv.controllers.reference import ReferenceController, set_initial_state

from bipedenv.bench import Cell, cell_env, run_cell
from bipedenv.envs.base import BipedEnv
from bipedenv.evaluation import EpisodeMetrics, evaluate
from bipedenv.models import build_model
from bipedenv.physics import BipedPhysics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "baselines"))
import benchmark_reference as bench_ref  # noqa: E402

ROBOT = "five_link"
# bipedenv bench's env defaults (10 physics steps per env step, reset noise), for comparing
# the benchmark's episode end with eval's and bench's
BENCH_ENV = {"frame_skip": 10, "reset_noise_scale": 0.005}


def _raw_loop(robot: str, terrain: Any, seed: int, n: int, mapping: str
              ) -> dict[str, np.ndarray]:
    """mj_step1 / controller / mj_step2 on the bare model: the controller loop of the thesis
    (and of the reference benchmark before it ran through the env)."""
    biped = build_model(robot, terrain)
    model = biped.model
    data = mujoco.MjData(model)
    controller = ReferenceController(model, robot, mapping=mapping)
    set_initial_state(model, data, robot, np.random.default_rng(seed))
    controller.reset()
    q, tau = [], []
    for _ in range(n):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controller(model, data)
        mujoco.mj_step2(model, data)
        q.append(data.qpos.copy())
        tau.append(data.actuator_force.copy())
    return {"qpos": np.array(q), "tau": np.array(tau)}


@pytest.mark.parametrize(("terrain", "mapping"), [("flat", "jt"), ("thesis", "osc")])
def test_benchmark_trajectory_is_the_raw_controller_loop_bit_for_bit(terrain: str,
                                                                     mapping: str) -> None:
    """Same arithmetic, so the benchmark numbers that no definition touches stay identical:
    the env in its benchmark setting (zero residual, frame_skip 1, no reset noise) steps
    exactly the physics of the bare controller loop."""
    n = 600
    t = bench_ref.make_episode_terrain(ROBOT, terrain, 0)
    result = bench_ref.run_episode(ROBOT, t, 0, n * 1e-3, mapping=mapping, record=True)
    raw = _raw_loop(ROBOT, t, 0, n, mapping)
    tr = result.trace
    assert tr is not None and tr["q"].shape[0] == n
    biped = build_model(ROBOT, t)
    qpos = [int(biped.model.joint(j).qposadr[0]) for j in biped.info.actuated_joints]
    np.testing.assert_array_equal(tr["q"], raw["qpos"][:, qpos])
    np.testing.assert_array_equal(tr["tau"], raw["tau"])


def test_metrics_are_computed_from_the_runners_recordings() -> None:
    """A short recorded episode: every extra metric recomputed by hand from result.trace."""
    t = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    r = bench_ref.run_episode(ROBOT, t, 0, 1.5, record=True)
    tr = r.trace
    assert tr is not None and r.success and r.fall_reason is None
    assert r.time == pytest.approx(1.5) and tr["t"].size == 1500
    # the touchdowns are the controller's step count in the recordings
    assert r.steps == int(tr["touchdowns"][-1]) == tr["touchdown_t"].size >= 3
    steady = tr["t"] >= (r.settling_time if r.settling_time is not None else 0.75)
    hip_x = tr["hip"][steady, 0]
    span = tr["t"][steady][-1] - tr["t"][steady][0]
    assert r.mean_speed == pytest.approx((hip_x[-1] - hip_x[0]) / span, rel=1e-12)
    knee = tr["tau"][steady][:, [1, 3]].ravel()  # left_knee, right_knee
    assert r.torque_ranges["knee"] == pytest.approx(
        (np.percentile(knee, 1), np.percentile(knee, 99)), rel=1e-12)
    pitch = tr["pitch"][steady, 0]
    assert r.trunk_pitch_range == pytest.approx(
        (np.percentile(pitch, 1), np.percentile(pitch, 99)), rel=1e-12)
    biped = build_model(ROBOT)
    weight = 9.81 * BipedPhysics(biped, mujoco.MjData(biped.model)).total_mass
    grf, stance = tr["grf"][steady], tr["stance"][steady]
    ratios = [abs(grf[k, s, 0] / grf[k, s, 1]) for k, s in enumerate(stance)
              if s >= 0 and grf[k, s, 1] > 0.2 * weight]
    assert r.max_friction_ratio == pytest.approx(max(ratios), rel=1e-12)
    power = np.abs(tr["tau"][steady] * tr["qd"][steady]).sum() * 1e-3
    assert r.cost_of_transport == pytest.approx(power / (weight * (hip_x[-1] - hip_x[0])),
                                                rel=1e-12)


def test_settling_and_double_peak_on_hand_made_recordings() -> None:
    # touchdown states: changing, then every step-to-step change within its tolerance
    states = [np.zeros(7), np.full(7, 0.5), np.full(7, 0.501), np.full(7, 0.502),
              np.full(7, 0.5025)]
    touchdowns = [(0.3 * i, s) for i, s in enumerate(states)]
    assert bench_ref._settling(touchdowns) == (1, 0.3)
    # one 0.3 s stance of two humps 0.2 s apart, one of a single hump (1 ms samples)
    weight = 300.0
    t = np.arange(0.0, 0.3, 1e-3)
    two = weight * (np.exp(-((t - 0.05) / 0.02) ** 2) + np.exp(-((t - 0.25) / 0.02) ** 2))
    one = weight * np.exp(-((t - 0.15) / 0.05) ** 2)
    fz = np.concatenate([[0.0], two + 2.0, [0.0] * 10, one + 2.0, [0.0]])
    grf = np.zeros((fz.size, 2, 2))
    grf[:, 0, 1] = fz
    assert bench_ref._double_peak_share(grf, 1e-3, weight) == 0.5


def _patched_fall(monkeypatch: pytest.MonkeyPatch, at: float) -> None:
    """The env's fall rule, made to fire at time ``at``."""
    original = BipedEnv._fall_cause

    def fall(self: BipedEnv) -> str:
        return "patched" if self.data.time >= at - 1e-9 else original(self)

    monkeypatch.setattr(BipedEnv, "_fall_cause", fall)


def test_the_fall_rule_is_the_envs_in_eval_bench_and_the_benchmark(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """One function decides a fall: patched in the env, it ends eval's, bench's and the
    benchmark's episodes alike, at the same step."""
    _patched_fall(monkeypatch, 0.25)
    cell = Cell(ROBOT, "flat", 0.0, 0.0, "reference", (0,), max_episode_steps=100)
    env_id, kwargs = cell_env(cell)
    (ev,) = evaluate("reference", env_id=env_id, seeds=[0], env_kwargs=kwargs,
                     max_episode_steps=100)
    (be,) = run_cell(cell)["episodes_detail"]
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    br = bench_ref.run_episode(ROBOT, flat, 0, 1.0, env_kwargs=BENCH_ENV)
    fine = bench_ref.run_episode(ROBOT, flat, 0, 1.0)  # the benchmark's own 1 kHz steps
    assert ev.fall == be["fall"] == br.fall_reason == fine.fall_reason == "patched"
    assert ev.as_dict() == be
    assert ev.duration == br.time == pytest.approx(0.25)
    assert fine.time == pytest.approx(0.25)
    assert not (ev.success or br.success or fine.success)


def test_a_fall_ends_the_episode_at_the_same_step_everywhere() -> None:
    """A real fall (bench's cell: a 20 N s backward trunk push at 0.3 s, the env's own push
    schedule): eval, bench and the benchmark stop at the same env step with the same cause;
    at the benchmark's 1 kHz env steps the same fall comes within that last 10 ms step."""
    cell = Cell(ROBOT, "flat", 0.0, 20.0, "reference", (0,), max_episode_steps=150,
                push_time=0.3)
    env_id, kwargs = cell_env(cell)
    (ev,) = evaluate("reference", env_id=env_id, seeds=[0], env_kwargs=kwargs,
                     max_episode_steps=150)
    (be,) = run_cell(cell)["episodes_detail"]
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    pushes = {"pushes": kwargs["pushes"]}
    br = bench_ref.run_episode(ROBOT, flat, 0, 1.5, env_kwargs={**BENCH_ENV, **pushes})
    fine = bench_ref.run_episode(ROBOT, flat, 0, 1.5,
                                 env_kwargs={"reset_noise_scale": 0.005, **pushes})
    assert ev.fall != "none" and ev.steps < 150
    assert ev.as_dict() == be
    assert (br.fall_reason, br.time, br.distance) == (ev.fall, ev.duration, ev.distance)
    assert fine.fall_reason == ev.fall
    assert ev.duration - 0.01 < fine.time <= ev.duration + 1e-9


def test_the_benchmarks_trunk_push_is_the_envs_push() -> None:
    """The benchmark's before_step push on the trunk (xfrc_applied at its CoM) and the env's
    own push schedule give the same trajectory, bit for bit."""
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    push = Push(0.2, (-60.0, 20.0), 0.2)
    hook = bench_ref.run_episode(ROBOT, flat, 0, 0.6, push=(push,), record=True)
    env = bench_ref.run_episode(ROBOT, flat, 0, 0.6, record=True,
                                env_kwargs={"pushes": [push]})
    assert hook.push_times == [pytest.approx(0.2)]
    assert hook.trace is not None and env.trace is not None
    np.testing.assert_array_equal(hook.trace["q"], env.trace["q"])
    np.testing.assert_array_equal(hook.trace["grf"], env.trace["grf"])


def test_steps_stop_the_episode_at_that_touchdown_as_a_success() -> None:
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    r = bench_ref.run_episode(ROBOT, flat, 0, 5.0, steps=3, record=True)
    assert r.success and r.steps == 3 and r.time < 5.0
    assert r.trace is not None
    counts = r.trace["touchdowns"]
    assert counts[-1] == 3 and counts[-2] == 2  # the step that counted the third touchdown
    # too few touchdowns in the time: not a success
    assert not bench_ref.run_episode(ROBOT, flat, 0, 0.5, steps=3).success


def test_runner_metrics_are_the_benchmark_episodes() -> None:
    """success, time, fall and distance are the runner's EpisodeMetrics of the same env."""
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    r = bench_ref.run_episode(ROBOT, flat, 1, 0.4)
    env_kwargs = {**bench_ref.BENCHMARK_ENV_KWARGS, "robot": ROBOT, "terrain": flat,
                  "pushes": []}
    (m,) = evaluate("reference", env_id=bench_ref.ENV_ID, seeds=[1], env_kwargs=env_kwargs,
                    max_episode_steps=400)
    assert isinstance(m, EpisodeMetrics)
    assert (r.success, r.time, r.distance) == (m.success, m.duration, m.distance)


def test_bad_pushes_are_refused() -> None:
    flat = bench_ref.make_episode_terrain(ROBOT, "flat", 0)
    with pytest.raises(ValueError, match="push target"):
        bench_ref.run_episode(ROBOT, flat, 0, 0.1, push=(Push(0.0, (1.0, 0.0), body="shin"),))
    with pytest.raises(ValueError, match="offset"):
        bench_ref.run_episode(ROBOT, flat, 0, 0.1, push=(Push(0.0, (1.0, 0.0), offset=0.1),))
