"""baselines/push_robustness.py and baselines/side_by_side.py: gait phase -> push time, the
pushed run is the unpushed one up to the push, the survival table and its largest survived
impulse, the side-by-side frames, a tiny reference-only grid end to end."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).parents[1] / "baselines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


pr = _load("push_robustness")
sbs = _load("side_by_side")
ENV5 = "BTSLIPWalker5LinkPush-v0"


# --- gait phase -> push time ---------------------------------------------------------------
def test_step_window_is_the_first_full_step_after_the_start() -> None:
    touchdowns = [2.5, 2.91, 3.11, 3.41, 3.72]
    assert pr.step_window(touchdowns, 3.0) == (3.11, 3.41)
    assert pr.step_window([3.41, 3.11, 2.0], 3.0) == (3.11, 3.41)  # order does not matter
    assert pr.step_window(touchdowns, 3.11) == (3.11, 3.41)  # a touchdown at the start counts
    assert pr.step_window(touchdowns, 3.5) is None  # one touchdown left: no full step
    assert pr.step_window([], 0.0) is None


def test_push_time_is_the_phase_of_the_step() -> None:
    window = (3.1, 3.5)
    assert pr.push_time(window, 0.0) == 3.1
    assert pr.push_time(window, 0.5) == pytest.approx(3.3)
    assert pr.push_time(window, 0.875) == pytest.approx(3.45)
    for bad in (-0.1, 1.0, 1.5):
        with pytest.raises(ValueError, match="gait phase"):
            pr.push_time(window, bad)


def test_make_push_sign_and_size() -> None:
    back = pr.make_push(3.2, 12.0, "backward", 0.2)
    assert back.force == pytest.approx((-60.0, 0.0)) and back.duration == 0.2
    assert back.body == "trunk" and back.time == 3.2
    assert pr.make_push(3.2, 12.0, "forward", 0.1).force == pytest.approx((120.0, 0.0))


def test_touchdowns_from_phases_and_from_contacts() -> None:
    tracker = pr.TouchdownTracker("five_link", 2)
    seq = [("stance", "swing"), ("stance", "swing"), ("trailing", "stance"),
           ("swing", "stance"), ("stance", "trailing"), ("stance", "swing")]
    for k, phases in enumerate(seq):
        tracker.update({"time": 0.01 * (k + 1), "phases": phases, "foot_contacts": [1, 1]})
    assert tracker.times == pytest.approx([0.03, 0.05])  # right lands, then left
    # Without phases: a foot landing after >= MIN_FLIGHT in the air (chatter ignored).
    tracker = pr.TouchdownTracker("seven_link", 2)
    contacts = {0.00: [1, 1, 1, 0], 0.01: [1, 1, 0, 0], 0.05: [1, 1, 0, 1],  # landed too soon
                0.06: [1, 1, 0, 0], 0.20: [0, 1, 1, 0], 0.21: [0, 0, 1, 1], 0.40: [1, 0, 1, 1]}
    for t, c in contacts.items():
        tracker.update({"time": t, "phases": (), "foot_contacts": c})
    assert tracker.times == pytest.approx([0.20, 0.40])


def _window(runner: object, seed: int) -> tuple[float, float]:
    base = runner.run([pr.Job(seed, (), until=1.6)])[0]
    assert not base.fell and base.end_time == pytest.approx(1.6)  # stopped by until
    window = pr.step_window(base.touchdowns, 0.5)
    assert window is not None
    return window


def test_pushed_run_is_the_unpushed_one_up_to_the_push() -> None:
    runner = pr.PolicyRunner(ENV5, "reference", batch=2)
    window = _window(runner, 4_000_000)
    t_push = pr.push_time(window, 0.5)
    push = pr.make_push(t_push, 8.0, "backward", 0.2)

    def trace(pushes: tuple) -> tuple[list[float], np.ndarray]:
        env = runner.make_env(pr.Job(4_000_000, pushes))
        obs, _ = env.reset(seed=4_000_000)
        times, rows = [], [obs]
        for _ in range(160):
            obs, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            times.append(float(info["time"]))
            rows.append(obs)
            if terminated or truncated:
                break
        env.close()
        return times, np.array(rows)

    times, unpushed = trace(())
    _, pushed = trace((push,))
    before = 1 + sum(t <= t_push for t in times)  # the reset obs and each step ending by then
    assert 10 < before < len(times)
    np.testing.assert_array_equal(pushed[:before], unpushed[:before])
    assert not np.array_equal(pushed[before + 5], unpushed[before + 5])  # the push acted


def test_snapshot_runs_equal_fresh_pushed_runs() -> None:
    """run_pushes (copies of one unpushed rollout) = a fresh reset with the push, falls and
    survivals alike; pushes of one phase share a snapshot."""
    runner = pr.PolicyRunner(ENV5, "reference", batch=3)
    window = _window(runner, 4_000_000)
    pushes = [pr.make_push(pr.push_time(window, ph), j, "backward", 0.2)
              for ph, j in [(0.0, 2.0), (0.5, 2.0), (0.5, 40.0)]]
    until = [p.time + 1.2 for p in pushes]
    copies = runner.run_pushes(4_000_000, pushes, until)
    fresh = runner.run([pr.Job(4_000_000, (p,), u) for p, u in zip(pushes, until, strict=True)])
    assert [(o.fell, o.fall, o.end_time) for o in copies] == [
        (o.fell, o.fall, o.end_time) for o in fresh]
    assert copies[2].fell and not copies[0].fell  # 40 N s topples the 5-link, 2 N s does not


# --- survival table and largest survived impulse --------------------------------------------
def _episodes(cells: dict[tuple[float, float], list[bool]]) -> list[dict]:
    return [{"seed": s, "direction": "backward", "phase": ph, "impulse": j, "survived": ok}
            for (ph, j), oks in cells.items() for s, ok in enumerate(oks)]


def test_survival_table_and_largest_survived() -> None:
    phases, impulses = [0.0, 0.5], [10.0, 20.0, 30.0, 40.0]
    cells = {
        (0.0, 10.0): [True, True], (0.0, 20.0): [True, False], (0.0, 30.0): [False, False],
        (0.0, 40.0): [True, True],  # a lucky survival above a failing impulse: not counted
        (0.5, 10.0): [False, False], (0.5, 20.0): [True, True], (0.5, 30.0): [True, True],
        (0.5, 40.0): [True, True],
    }
    surv = pr.survival_table(_episodes(cells), "backward", phases, impulses)
    np.testing.assert_array_equal(surv, [[1.0, 0.0], [0.5, 1.0], [0.0, 1.0], [1.0, 1.0]])
    assert pr.largest_survived(surv, impulses, 0.5) == [20.0, 0.0]
    assert pr.largest_survived(surv, impulses, 1.0) == [10.0, 0.0]
    # a missing cell (NaN) fails
    surv[1, 0] = np.nan
    assert pr.largest_survived(surv, impulses, 0.5) == [10.0, 0.0]
    assert pr.survival_table([], "forward", phases, impulses).shape == (4, 2)


def test_summary_ratios_and_table() -> None:
    phases, impulses = [0.0, 0.5], [10.0, 20.0, 30.0]
    ref = {(0.0, 10.0): [True], (0.0, 20.0): [False], (0.0, 30.0): [False],
           (0.5, 10.0): [True], (0.5, 20.0): [True], (0.5, 30.0): [False]}
    res = {(0.0, 10.0): [True], (0.0, 20.0): [True], (0.0, 30.0): [True],
           (0.5, 10.0): [True], (0.5, 20.0): [True], (0.5, 30.0): [False]}
    result = {"grid": {"phases": phases, "impulses": impulses, "directions": ["backward"]},
              "policies": [{"label": "reference", "episodes": _episodes(ref)},
                           {"label": "residual", "episodes": _episodes(res)}]}
    summary = pr.summarize(result, 0.5)
    rows = summary["backward"]
    assert rows[0]["largest"] == [10.0, 20.0] and rows[1]["largest"] == [30.0, 20.0]
    assert rows[1]["ratio"] == [3.0, 1.0] and rows[1]["min_ratio"] == 1.0
    assert rows[1]["saturated"] == [True, False]
    text = pr.format_table(summary, phases, 0.5, 1)
    assert ">=3.00" in text and "1.00" in text
    assert "min ratio residual / reference over phases: 1.00 (target >= 1.5: not met)" in text
    assert pr.ratio(5.0, 0.0) == math.inf and math.isnan(pr.ratio(0.0, 0.0))


# --- side by side ----------------------------------------------------------------------------
def test_side_by_side_frames() -> None:
    left = [np.full((24, 32, 3), k, dtype=np.uint8) for k in range(3)]
    right = [np.full((24, 40, 3), 100 + k, dtype=np.uint8) for k in range(5)]
    pairs = sbs.pair_frames(left, right)
    assert len(pairs) == 5
    assert all(a is left[2] for a, _ in pairs[2:])  # the shorter side holds its last frame
    frame = sbs.compose(*pairs[4])
    assert frame.shape == (24, 32 + 8 + 40, 3) and frame.dtype == np.uint8
    assert (frame[:, :32] == 2).all() and (frame[:, 32:40] == 0).all()
    assert (frame[:, 40:] == 104).all()
    with pytest.raises(ValueError, match="same height"):
        sbs.compose(left[0], np.zeros((10, 8, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="at least one frame"):
        sbs.pair_frames([], right)
    labelled = sbs.label_frame(np.zeros((120, 160, 4), dtype=np.uint8), ["reference", "t"])
    assert labelled.shape == (120, 160, 3) and labelled.any()  # text drawn, alpha dropped


def test_side_by_side_video_file(tmp_path: Path) -> None:
    left = [np.full((48, 64, 3), 40 * k, dtype=np.uint8) for k in range(4)]
    right = [np.full((48, 64, 3), 200, dtype=np.uint8) for _ in range(6)]
    path = tmp_path / "v" / "clip.mp4"
    assert sbs.write_video(path, left, right, fps=5) == 6
    assert path.stat().st_size > 0


def test_seed_from_eval(tmp_path: Path) -> None:
    def write(name: str, falls: dict[int, str]) -> Path:
        path = tmp_path / name
        path.write_text(json.dumps({"episodes": [{"seed": s, "fall": f}
                                                  for s, f in falls.items()]}))
        return path

    ref = write("ref.json", {5: "none", 6: "trunk_pitch", 7: "trunk_pitch"})
    pol = write("pol.json", {5: "none", 6: "trunk_pitch", 7: "none"})
    assert sbs.seed_from_eval(ref, pol) == 7
    assert sbs.seed_from_eval(pol, ref) is None
    with pytest.raises(SystemExit, match="not a 'bipedenv eval --json'"):
        sbs.seed_from_eval(tmp_path / "missing.json", pol)


# --- end to end ------------------------------------------------------------------------------
def test_quick_grid_reference_only(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "fig.png"
    rc = pr.main(["--env-id", ENV5, "--quick", "--phases", "2", "--impulses", "2", "40",
                  "--start-after", "0.5", "--horizon", "0.3", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "largest impulse survived" in text and "reference" in text
    assert out.is_file()
    data = json.loads(out.with_suffix(".json").read_text())
    (pol,) = data["policies"]
    assert pol["label"] == "reference" and len(pol["episodes"]) == 4
    assert data["grid"]["phases"] == [0.0, 0.5] and data["grid"]["seeds"] == [4_000_000]
    times = {e["push_time"] for e in pol["episodes"]}
    (window,) = [b["window"] for b in pol["baseline"]]
    assert sorted(times) == pytest.approx([window[0], (window[0] + window[1]) / 2])
    # 40 N s on the 5-link is far beyond what it survives; 2 N s at least not worse
    by = {(e["phase"], e["impulse"]): e["survived"] for e in pol["episodes"]}
    assert not by[(0.0, 40.0)] and not by[(0.5, 40.0)]


def test_cli_errors(capsys: pytest.CaptureFixture) -> None:
    for argv, msg in [
        (["--env-id", ENV5, "--policies", "nope.zip"], "no model file at nope.zip"),
        (["--env-id", ENV5, "--policies", "pretrained:nope"], "unknown pretrained model"),
        (["--env-id", ENV5, "--phases", "0"], "--phases must be"),
        (["--env-id", ENV5, "--impulses", "5", "5"], "distinct"),
        (["--env-id", ENV5, "--labels", "a", "b"], "one label per policy"),
        (["--env-id", "BTSLIPWalker-v0"], "invalid choice"),
    ]:
        with pytest.raises(SystemExit) as err:
            pr.parse_args(argv)
        assert err.value.code == 2
        assert msg in capsys.readouterr().err


def test_the_scripts_take_a_shipped_model_by_name(capsys: pytest.CaptureFixture) -> None:
    args = pr.parse_args(["--env-id", ENV5, "--policies", "reference",
                          "pretrained:push5-command-ppo"])
    assert args.policies == ["reference", "pretrained:push5-command-ppo"]
    for argv, msg in [
        (["--env-id", ENV5, "--policy", "reference"], "must be a trained model"),
        (["--env-id", ENV5, "--policy", "pretrained:nope"], "unknown pretrained model"),
        (["--env-id", ENV5, "--policy", "nope.zip"], "no model file at nope.zip"),
    ]:
        with pytest.raises(SystemExit) as err:
            sbs.main(argv)
        assert err.value.code == 2
        assert msg in capsys.readouterr().err


def test_env_kwargs_one_for_all_or_one_per_policy(capsys: pytest.CaptureFixture) -> None:
    back = '{"reference_params": {"fsm": {"backward_steps": true}}}'
    assert pr.env_kwargs_list(["reference", "reference"], None) == [{}, {}]
    assert pr.env_kwargs_list(["reference", "reference"], ["{}", back]) == [
        {}, {"reference_params": {"fsm": {"backward_steps": True}}}]
    assert pr.env_kwargs_list(["reference", "reference"], ['{"friction": 0.5}']) == [
        {"friction": 0.5}, {"friction": 0.5}]
    for texts, match in ((["{}", "{}", "{}"], "one per policy"), (["[1]"], "a JSON object"),
                         (["{x"], "must be a JSON object, got '{x'"),
                         (['{"push_rate": 1.0}'], "the grid's own")):
        with pytest.raises(ValueError, match=match):
            pr.env_kwargs_list(["reference", "reference"], texts)
    with pytest.raises(SystemExit):
        pr.parse_args(["--env-id", "BTSLIPWalker5LinkPush-v0", "--env-kwargs", "{x"])
    assert "--env-kwargs must be a JSON object, got '{x'" in capsys.readouterr().err
    # recorded with each policy, on the env the runner makes
    runner = pr.PolicyRunner("BTSLIPWalker5LinkPush-v0", "reference", 1, {"friction": 0.5})
    env = runner.make_env(pr.Job(pr.SEED0, ()))
    assert env.unwrapped.biped.friction == 0.5
    env.close()
