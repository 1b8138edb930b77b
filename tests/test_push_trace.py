"""baselines/push_trace.py: one grid cell of push_robustness, step by step."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).parents[1] / "baselines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


pt = _load("push_trace")
pr = pt._robustness()
ENV5 = "BTSLIPWalker5LinkPush-v0"


@pytest.fixture(scope="module")
def small_and_large() -> tuple[dict, dict]:
    # the 5-link reference survives 5 N s at every phase and falls to 16 (docs/results.md)
    return (pt.trace(ENV5, "reference", pr.SEED0, 0.5, 2.0, horizon=1.0, every=1),
            pt.trace(ENV5, "reference", pr.SEED0, 0.5, 16.0, horizon=1.0, every=1))


def test_the_push_lands_where_push_robustness_puts_it(small_and_large) -> None:
    small, large = small_and_large
    assert small["push_time"] == large["push_time"]
    t0, t1 = small["window"]
    assert small["push_time"] == pytest.approx(t0 + 0.5 * (t1 - t0))
    # the push acts for its 0.2 s, from the push time on, in the rows
    active = [r["time"] for r in large["rows"] if r["push_active"]]
    assert active and min(active) >= large["push_time"] - 1e-9
    assert max(active) <= large["push_time"] + 0.2 + 0.011
    # the rows start 0.1 s before the push; before it both episodes are the same
    first = large["rows"][0]["time"]
    assert first == pytest.approx(large["push_time"] - 0.1, abs=0.011)
    before = [(a, b) for a, b in zip(small["rows"], large["rows"], strict=False)
              if a["time"] < small["push_time"]]
    assert before and all(a == b for a, b in before)


def test_a_small_push_is_survived_and_a_large_one_is_not(small_and_large) -> None:
    small, large = small_and_large
    assert small["survived"] and small["fall"] == "none"
    assert small["end_time"] == pytest.approx(small["push_time"] + 0.2 + 1.0, abs=0.011)
    assert not large["survived"] and large["fall"] != "none"
    assert large["end_time"] < large["push_time"] + 1.2
    # the reference acts with a zero action; the rows hold both legs
    assert small["max_abs_action"] == 0.0
    row = small["rows"][0]
    assert len(row["phases"]) == len(row["foot_minus_hip_x"]) == len(row["foot_contact"]) == 2
    text = pt.format_trace(large)
    assert f"fell ({large['fall']})" in text and "16 N s at phase 0.5" in text


def test_bad_input_names_the_value() -> None:
    with pytest.raises(ValueError, match="'sideways'.*valid choices"):
        pt.trace(ENV5, "reference", pr.SEED0, 0.5, 2.0, direction="sideways")
    with pytest.raises(ValueError, match="impulse must be > 0"):
        pt.trace(ENV5, "reference", pr.SEED0, 0.5, 0.0)
    with pytest.raises(ValueError, match="gait phase must be in"):
        pt.trace(ENV5, "reference", pr.SEED0, 1.0, 2.0, horizon=0.5)
    with pytest.raises(SystemExit):
        pt.parse_args(["--env-id", ENV5, "--phase", "0.5", "--impulse", "-1"])


def test_env_kwargs_reach_the_env_backward_steps_survive_a_mid_step_push() -> None:
    """The 7-link reference falls to 42 N s backward at mid-step (docs/results.md's trace); with
    the controller's ``backward_steps`` (``--env-kwargs``) it steps back and walks on
    backwards instead of falling, the episode identical up to the push."""
    env7, back = "BTSLIPWalkerPush-v0", {"reference_params": {"fsm": {"backward_steps": True}}}
    default = pt.trace(env7, "reference", pr.SEED0, 0.5, 42.0, horizon=2.0, every=10)
    stepped = pt.trace(env7, "reference", pr.SEED0, 0.5, 42.0, horizon=2.0, every=10,
                       env_kwargs=back)
    assert not default["survived"] and default["fall"] == "trunk_pitch"
    assert stepped["survived"]
    assert stepped["push_time"] == default["push_time"]
    assert stepped["rows"][0] == default["rows"][0]
    assert stepped["rows"][-1]["x_velocity"] < 0.0  # walking backwards, not recovered forwards
    with pytest.raises(ValueError, match=r"\['pushes'\] are the grid's own"):
        pt.trace(env7, "reference", pr.SEED0, 0.5, 42.0, env_kwargs={"pushes": []})
