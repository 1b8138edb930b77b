"""The evaluation loop: metrics, seeding, the reference through torque-mode predict and through
a zero residual, model loading errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipedenv.evaluation import (
    EpisodeMetrics,
    EpisodeRecorder,
    evaluate,
    load_policy,
    make_env,
    normalizer_path,
    run_episode,
    summarize,
)

FLAT = "BTSLIPWalker7Link-v0"


class ZeroTorque:
    """Torque mode with zero action: the robot collapses."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(6, dtype=np.float32), state


def test_reference_walks_flat_ground() -> None:
    results = evaluate("reference", env_id=FLAT, episodes=2, max_episode_steps=300)
    assert [r.seed for r in results] == [0, 1]
    for r in results:
        assert r.success and r.fall == "none"
        assert r.steps == 300 and r.duration == pytest.approx(3.0)
        # the 7-link's nominal gait is ~0.8 m/s
        assert 0.6 < r.mean_speed < 1.1
        assert r.distance == pytest.approx(r.mean_speed * r.duration)


@pytest.mark.parametrize("mode", ["residual", "torque"])
def test_cost_of_transport_is_the_motor_work_over_weight_times_distance(mode: str) -> None:
    """The documented CoT, sum |tau omega| dt / (m g distance) with the motor power sampled
    once per env step, computed here from MuJoCo's own actuator force and velocity, the
    model's body masses and the recorded hip positions."""
    # torque mode: the reference's torques held for one physics step (frame_skip 1) walk
    steps, kwargs = (250, {}) if mode == "residual" else (600, {"frame_skip": 1,
                                                                "reference_in_loop": True})
    env = make_env(FLAT, max_episode_steps=steps, action_mode=mode, **kwargs)
    base = env.unwrapped
    model, data = base.model, base.data
    power: list[float] = []
    x: list[float] = []

    def record(info: dict) -> None:
        power.append(float(np.sum(np.abs(data.actuator_force * data.actuator_velocity))))
        x.append(float(info["x_position"]))

    try:
        _, info = env.reset(seed=4)
        x0 = float(info["x_position"])
        policy = load_policy("reference", env)
        r = run_episode(env, policy, seed=4, on_step=record)
    finally:
        env.close()
    dt = base.frame_skip * model.opt.timestep
    weight = float(np.sum(model.body_mass)) * 9.81
    distance = x[-1] - x0
    assert r.steps == len(power) == steps and distance > 0.4
    assert r.distance == pytest.approx(distance, rel=1e-12)
    assert r.cost_of_transport == pytest.approx(sum(power) * dt / (weight * distance),
                                                rel=1e-6)


def test_torque_predict_and_zero_residual_give_the_same_metrics() -> None:
    """frame_skip=1, so torque-mode predict replays the reference with one physics step of
    hold; a zero residual is the reference itself."""
    kwargs = {"frame_skip": 1}
    torque = evaluate("reference", env_id=FLAT, seeds=[3], max_episode_steps=1200,
                      env_kwargs={**kwargs, "action_mode": "torque",
                                  "reference_in_loop": True})[0]
    residual = evaluate("reference", env_id=FLAT, seeds=[3], max_episode_steps=1200,
                        env_kwargs={**kwargs, "action_mode": "residual"})[0]
    assert torque.success == residual.success is True
    assert torque.fall == residual.fall == "none"
    assert torque.steps == residual.steps
    assert torque.distance == pytest.approx(residual.distance, rel=0.02)
    assert torque.mean_speed == pytest.approx(residual.mean_speed, rel=0.02)
    assert torque.cost_of_transport == pytest.approx(residual.cost_of_transport, rel=0.05)


def test_episodes_depend_only_on_their_seed() -> None:
    a = evaluate("reference", env_id="BTSLIPWalkerRough-v0", seeds=[5, 6], max_episode_steps=150)
    b = evaluate("reference", env_id="BTSLIPWalkerRough-v0", seeds=[6], max_episode_steps=150)
    assert a[1] == b[0]
    assert a[0] != a[1]


def test_a_fall_is_reported_with_its_cause() -> None:
    env = make_env(FLAT, max_episode_steps=300, action_mode="torque")
    try:
        r = run_episode(env, ZeroTorque(), seed=0)
    finally:
        env.close()
    assert not r.success
    assert r.fall != "none" and r.steps < 300
    s = summarize([r])
    assert s.falls == {r.fall: 1} and s.success_rate == 0.0


def test_summary_and_json_safe_cost_of_transport() -> None:
    still = EpisodeMetrics(seed=0, success=False, distance=0.0, duration=1.0, mean_speed=0.0,
                           cost_of_transport=math.inf, fall="trunk_pitch", steps=10,
                           episode_return=1.0)
    walk = EpisodeMetrics(seed=1, success=True, distance=2.0, duration=2.0, mean_speed=1.0,
                          cost_of_transport=0.5, fall="none", steps=20, episode_return=3.0)
    s = summarize([still, walk])
    assert s.success_rate == 0.5 and s.distance_mean == 1.0
    assert s.cost_of_transport_mean == 0.5  # the infinite one is left out
    assert s.falls == {"trunk_pitch": 1}
    assert still.as_dict()["cost_of_transport"] is None
    with pytest.raises(ValueError, match="zero episodes"):
        summarize([])


def test_bad_input_names_the_choices(tmp_path) -> None:
    with pytest.raises(ValueError, match="valid choices"):
        make_env("Walker2d-v5")
    env = make_env(FLAT, max_episode_steps=10)
    try:
        with pytest.raises(ValueError, match="'reference' or a path"):
            load_policy("ppo", env)
        with pytest.raises(ValueError, match="no model file"):
            load_policy(str(tmp_path / "missing.zip"), env)
        bad = tmp_path / "bad.zip"
        bad.write_text("not a zip")
        with pytest.raises(ValueError, match="not a Stable-Baselines3 model"):
            load_policy(str(bad), env)
    finally:
        env.close()


def test_normalizer_next_to_final_best_and_checkpoint_models(tmp_path) -> None:
    (tmp_path / "vecnormalize.pkl").write_bytes(b"")
    (tmp_path / "best_model_vecnormalize.pkl").write_bytes(b"")
    (tmp_path / "rl_model_vecnormalize_100_steps.pkl").write_bytes(b"")
    assert normalizer_path(tmp_path / "model.zip") == tmp_path / "vecnormalize.pkl"
    assert normalizer_path(tmp_path / "best_model.zip") == tmp_path / "best_model_vecnormalize.pkl"
    assert (normalizer_path(tmp_path / "rl_model_100_steps.zip")
            == tmp_path / "rl_model_vecnormalize_100_steps.pkl")
    assert normalizer_path(tmp_path / "sub" / "model.zip") is None


def test_recorder_keeps_one_row_per_step_from_the_envs_data() -> None:
    """EpisodeRecorder: a row per env step, the same time and hip as the env's info, the
    controller's touchdowns at the step that counted them."""
    env = make_env(FLAT, max_episode_steps=120, frame_skip=1)
    times: list[float] = []
    hips: list[float] = []

    def info_seen(info: dict) -> None:
        times.append(float(info["time"]))
        hips.append(float(env.unwrapped.physics.hip_position()[0]))

    try:
        recorder = EpisodeRecorder(env)
        r = run_episode(env, load_policy("reference", env), seed=2, recorder=recorder,
                        on_step=info_seen)
    finally:
        env.close()
    tr = recorder.arrays()
    assert len(recorder) == r.steps == 120
    np.testing.assert_array_equal(tr["t"], times)
    np.testing.assert_array_equal(tr["hip"][:, 0], hips)
    assert tr["q"].shape == tr["tau"].shape == (120, 6) and tr["grf"].shape == (120, 2, 2)
    rows = np.flatnonzero(np.diff(tr["touchdowns"], prepend=0))
    starts = np.concatenate([[recorder.t0], tr["t"][:-1]])
    np.testing.assert_array_equal(recorder.touchdown_times, starts[rows])
    assert set(tr["stance"]) <= {-1, 0, 1}


def test_before_step_runs_before_every_step_and_stop_truncates() -> None:
    env = make_env(FLAT, max_episode_steps=300)
    seen: list[float] = []
    try:
        policy = load_policy("reference", env)
        r = run_episode(env, policy, seed=0,
                        before_step=lambda biped: seen.append(float(biped.data.time)),
                        stop=lambda info: info["time"] >= 0.5 - 1e-9)
    finally:
        env.close()
    assert r.steps == len(seen) == 50 and seen[0] == 0.0
    assert r.duration == pytest.approx(0.5) and r.fall == "none"
    assert r.success  # a stop is a truncation: walked, no fall
