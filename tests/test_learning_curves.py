"""baselines/learning_curves.py: monitor segments in order, survival, averages, the figure."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "learning_curves", Path(__file__).parents[1] / "baselines" / "learning_curves.py")
lc = importlib.util.module_from_spec(_SPEC)
sys.modules["learning_curves"] = lc  # its dataclasses look their module up there
_SPEC.loader.exec_module(lc)


def _monitor(path: Path, lengths: list[int]) -> None:
    rows = "".join(f"1.0,{n},0.1,0.5\n" for n in lengths)
    path.write_text('#{"t_start": 0, "env_id": "None"}\nr,l,t,x_position\n' + rows)


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    (run / "monitor").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({
        "algo": "ppo", "env_id": "BTSLIPWalker5LinkPush-v0", "seed": 3,
        "env_kwargs": {"action_mode": "command"}, "max_episode_steps": 100}))
    # the resumed segment's file sorts before the first by name: order must come from its start
    _monitor(run / "monitor" / "train_from_250.monitor.csv", [100, 40])
    _monitor(run / "monitor" / "train_from_0.monitor.csv", [100, 50, 100])
    (run / "evaluations.csv").write_text("timesteps,success_rate\n0,0.2\n250,0.5\n")
    return run


def test_monitor_segments_in_step_order_and_survival(tmp_path: Path) -> None:
    steps, alive = lc.read_monitor(_run(tmp_path), max_episode_steps=100)
    np.testing.assert_array_equal(steps, [100, 150, 250, 350, 390])
    np.testing.assert_array_equal(alive, [1, 0, 1, 1, 0])


def test_moving_average_uses_at_most_the_window() -> None:
    np.testing.assert_allclose(lc.moving_average(np.array([1.0, 0.0, 1.0, 1.0]), 2),
                               [1.0, 0.5, 0.5, 1.0])


def test_run_curve_figure_and_reference_line(tmp_path: Path, capsys) -> None:
    run = _run(tmp_path)
    curve = lc.read_run(run, window=2)
    assert curve.label == "ppo command s3" and curve.validation == [(0, 0.2), (250, 0.5)]
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps({"env_id": "BTSLIPWalker5LinkPush-v0",
                               "summary": {"success_rate": 0.44}}))
    out = tmp_path / "fig.png"
    assert lc.main([str(run), "--reference", str(ref), "--window", "2", "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    assert "390 steps, training survival 0.50" in capsys.readouterr().out


def test_bad_inputs_are_named(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="no readable run.json"):
        lc.read_run(tmp_path)
    with pytest.raises(SystemExit):
        lc.main([str(_run(tmp_path)), "--window", "0", "--out", str(tmp_path / "x.png")])


def test_labels_name_each_run(tmp_path: Path, capsys) -> None:
    run = _run(tmp_path)
    out = tmp_path / "fig.png"
    assert lc.main([str(run), "--labels", "lin lr s3", "--window", "2", "--out", str(out)]) == 0
    assert "lin lr s3: 390 steps" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # one label per run
        lc.main([str(run), "--labels", "a", "b", "--out", str(out)])
