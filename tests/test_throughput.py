"""The throughput benchmark (``bipedenv bench-speed``, ``benchmarks/throughput.py``): every row
and target is there and finite after a short run; the targets are judged from the rows. The
rates themselves are the benchmark's job, not a test's (this machine is shared and noisy)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bipedenv import throughput
from bipedenv.cli import main

ROOT = Path(__file__).resolve().parents[1]
_MODES = ("env torque", "env torque, reference_in_loop=True", "env residual")
ENV_ROWS = (*_MODES, *(f"raw mj_step, replay of '{m}'" for m in _MODES),
            "raw mj_step, zero torque from the walking start")
VECTOR_ROWS = tuple(f"{kind} x{n}" for kind in throughput.VECTOR_KINDS for n in (1, 2)) + tuple(
    f"{kind} x2 / x1" for kind in throughput.VECTOR_KINDS)


def _ratio(entry: dict) -> float:
    return entry.get("ratio_to_raw", entry.get("ratio", entry.get("ratio_to_mj_step_cost")))


def test_a_short_run_fills_every_row_including_the_vector_envs() -> None:
    results = throughput.measure(0.1, vector=True, rounds=2, robots=("five_link",))
    row = results["robots"]["five_link"]
    expected = (*ENV_ROWS, *VECTOR_ROWS, "controller alone (fast)", "controller alone (python)",
                "rollout 1 thread", "rollout 2 threads")
    assert set(row) == set(expected)
    for name in expected:
        value = _ratio(row[name])
        assert math.isfinite(value) and value > 0, (name, value)
    assert len(row["AsyncVectorEnv x2 / x1"]["per_round"]) == 2
    assert results["walker2d_v5"]["frame_skip"] == 4 and results["walker2d_v5"]["ratio_to_raw"] > 0
    # every target row was measured, so every target is judged
    assert [t["row"] for t in results["targets"]] == [t[0] for t in throughput.TARGETS]
    text = throughput.table(results)
    assert "| five_link | AsyncVectorEnv x2 / x1 |" in text and "| met |" in text
    json.dumps(results)


def test_targets_are_judged_from_the_measured_ratios() -> None:
    row = {"env torque": {"ratio_to_raw": 0.89}, "env residual": {"ratio_to_raw": 0.5},
           "AsyncVectorEnv x2 / x1": {"ratio": 1.7}}
    judged = {t["row"]: t["met"] for t in throughput.targets({"robots": {"seven_link": row}})}
    assert judged == {"env torque": False, "env residual": True, "AsyncVectorEnv x2 / x1": True}


def test_cli_and_script_print_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench-speed", "--seconds", "0.1", "--rounds", "1", "--robot", "seven_link",
                 "--skip-vector", "--json"]) == 0
    results = json.loads(capsys.readouterr().out)
    assert set(results["robots"]) == {"seven_link"}
    assert "AsyncVectorEnv x1" not in results["robots"]["seven_link"]
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--seconds",
                          "0.05", "--rounds", "1", "--robot", "five_link", "--skip-vector"],
                         capture_output=True, text=True, timeout=300, check=True)
    assert "| five_link | env torque |" in out.stdout and "| target |" in out.stdout


@pytest.mark.parametrize(("argv", "match"),
                         [(["--seconds", "0"], "--seconds: must be a number in [0.01, 3600]"),
                          (["--rounds", "0"], "--rounds: must be an integer in [1, 1000]")])
def test_bad_arguments_are_usage_errors(argv: list[str], match: str,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["bench-speed", *argv])
    assert exit_info.value.code == 2 and match in capsys.readouterr().err


@pytest.mark.parametrize("mode", ["torque", "residual"])
def test_step_profile_accounts_for_the_step(mode: str) -> None:
    parts = throughput.profile_step("five_link", mode, steps=60)
    total = parts["env step, total"]
    rest = "rest of step() (rewards, wrappers, dict merge)"
    measured = {k: v for k, v in parts.items() if not k.startswith(" ")
                and k not in ("env step, total", rest) and not k.startswith("raw physics")}
    # every part the step calls was actually timed (a timer not installed, or installed on
    # something the step never calls, leaves its part out or at zero)
    for part in ("action check", "physics loop (_simulate)", "contact scan",
                 "trunk height (hfield lookup)", "fall check", "observation", "info dict"):
        assert parts.get(part, 0.0) > 0, part
    assert parts["physics loop (_simulate)"] > 0.3 * total  # the physics is most of a step
    # The timers nest inside the total's loop: the separately timed parts cannot add up to
    # more than it, unless a part is counted twice (a nested part, or one listed under the
    # physics loop, added to the top level). The 'rest' row is what they leave.
    assert sum(measured.values()) <= total
    assert parts[rest] == pytest.approx(total - sum(measured.values()), rel=1e-9, abs=1e-9)
    # The controller runs inside the physics loop in residual mode only; the compiled step
    # loop (bipedenv.steploop) calls it from inside the kernel, where no Python timer sees it.
    calls = parts.get("  reference controller calls")
    if mode == "torque":
        assert calls is None
    elif calls is not None:  # the Python loop: listed under the physics loop it runs in
        assert calls <= parts["physics loop (_simulate)"]
    assert parts["raw physics of the same steps (replay)"] > 0


def test_batched_table_has_every_row_and_target() -> None:
    """bench-speed --batched, tiny budget: every probe measured, every ratio and projection
    consistent with its rows (speed itself is the benchmark's business, not the test's)."""
    from bipedenv.batched_throughput import BATCHED_TARGETS, measure_batched, table_batched

    found = measure_batched(0.02, rounds=1, robots=["five_link"], ppo=False)
    row = found["robots"]["five_link"]
    for probe in ("single env residual", "batched residual x1 threads",
                  "batched residual x2 threads", "SubprocVecEnv residual x2 workers",
                  "batched torque x2 threads", "raw mj_step replay x2 threads",
                  "mujoco.rollout replay x2 threads"):
        assert row[probe]["per_s"] > 0
    ratio = row["batched residual / single env"]["ratio"]
    assert ratio == pytest.approx(row["batched residual x2 threads"]["per_s"]
                                  / row["single env residual"]["per_s"])
    for mode in ("residual", "torque"):
        s = row[f"serial fraction {mode}"]
        assert 0.0 < s["serial_fraction"] < 1.0
        assert s["gil_bound_64"] == pytest.approx(min(64.0, 1.0 / s["serial_fraction"]))
        assert s["amdahl_2"] <= s["gil_bound_2"] <= 2.0
    names = {t["row"] for t in found["targets"]}
    assert names == {n for n, _, _ in BATCHED_TARGETS if not n.startswith("PPO")}
    assert "| five_link | batched residual / single env |" in table_batched(found)


def test_batched_torque_probe_counts_only_physics_steps() -> None:
    """A sub-env whose episode ended resets on the next batch step without any physics (the
    NEXT_STEP autoreset), so the torque probe must not count frame_skip steps for it."""
    from bipedenv.batched_throughput import _physics_probe
    from bipedenv.vector import BipedVectorEnv

    push = np.ones((3, 4), dtype=np.float32)  # full torque: the 5-link falls within steps
    counts = []
    for probe_it in (False, True):
        venv = BipedVectorEnv(num_envs=3, num_threads=1, robot="five_link",
                              action_mode="torque")
        try:
            venv.reset(seed=0)
            while not venv._done.any():
                venv.step(push)
            if probe_it:
                counts.append(_physics_probe(venv, lambda: push)())
                continue
            stepped = 0
            for _ in range(5):
                stepped += int(np.count_nonzero(~venv._done))
                venv.step(push)
            counts.append(stepped * venv.envs[0].frame_skip)
            full = 5 * venv.num_envs * venv.envs[0].frame_skip
        finally:
            venv.close()
    assert counts[1] == counts[0]
    assert counts[0] < full  # a reset step was left out


def test_torque_parts_table(capsys) -> None:
    """benchmarks/torque_parts.py, tiny budget: one row per robot, shares that add up."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "torque_parts.py"
    spec = importlib.util.spec_from_file_location("torque_parts", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    share, length = mod.reset_share("five_link", 60)
    assert 0.0 < share < 1.0 and length > 1.0  # the probe's torques do end episodes
    parts = mod.step_parts("five_link", 20)
    assert sum(parts.values()) == pytest.approx(1.0)
    assert all(v > 0 for k, v in parts.items() if k != "the rest")
    ratio, kernel_us, raw_us = mod.kernel_over_raw("five_link", repeats=3)
    assert ratio == pytest.approx(kernel_us / raw_us)
    mod.main(["--steps", "30", "--robots", "five_link"])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| five")]
    assert len(rows) == 1 and rows[0].count("|") == 11
    with pytest.raises(SystemExit):
        mod.main(["--steps", "0"])
