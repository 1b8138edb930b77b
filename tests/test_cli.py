"""The ``bipedenv`` command line: help for every subcommand, eval, bench --quick, a short train
whose model eval loads, demo and video writing their files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bipedenv.cli import main

COMMANDS = {
    "demo": "--seconds",
    "eval": "--episodes",
    "video": "--fps",
    "bench": "--ray-address",
    "train": "--algo",
    "curves": "--runs",
    "bench-speed": "--skip-vector",
}


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert COMMANDS[command] in capsys.readouterr().out


def test_eval_reference_succeeds_on_flat_ground(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--policy", "reference", "--env-id", "BTSLIPWalker7Link-v0",
                 "--episodes", "2", "--max-steps", "200", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["summary"]["success_rate"] == 1.0
    assert record["summary"]["distance_mean"] > 1.0
    assert len(record["episodes"]) == 2


def test_bad_policy_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "--policy", "nonsense", "--episodes", "1"])
    assert exit_info.value.code == 2
    assert "'reference' or a path" in capsys.readouterr().err


def test_bench_quick_writes_its_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    table = (tmp_path / "results.md").read_text()
    assert table in out
    assert table.count("| seven_link |") == 4
    assert f"wrote {tmp_path / 'results.csv'}" in out
    assert (tmp_path / "heatmap_seven_link_reference_rough.png").is_file()


def test_train_then_eval_the_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--mode", "residual", "--timesteps", "2048",
                 "--env-id", "BTSLIPWalker7Link-v0", "--seed", "0", "--out", str(out),
                 "--n-envs", "2", "--set", "n_steps=512", "--set", "batch_size=128",
                 "--set", "n_epochs=2", "--eval-freq", "2048", "--eval-episodes", "1",
                 "--eval-max-steps", "100", "--no-progress"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert (out / "model.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    assert main(["eval", "--policy", str(out / "model.zip"), "--episodes", "2",
                 "--max-steps", "100", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["env_id"] == "BTSLIPWalker7Link-v0"
    assert record["env_kwargs"]["action_mode"] == "residual"
    summary = record["summary"]
    assert summary["episodes"] == 2 and 0.0 <= summary["success_rate"] <= 1.0
    assert all(e["steps"] >= 1 for e in record["episodes"])
    # the same model through the benchmark grid, on its own robot only
    assert main(["bench", "--quick", "--no-reference", "--policy", str(out / "model.zip"),
                 "--out", str(tmp_path / "bench")]) == 0
    table = (tmp_path / "bench" / "results.md").read_text()
    assert table.count("| seven_link |") == 4 and table.count("| run |") == 4


def test_demo_and_video_write_their_files(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--seconds", "0.4", "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "distance" in out and "success" in out
    for name in ("seven_link_thesis.mp4", "com.png", "torques.png", "grf.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 0, name
    video = tmp_path / "ref.mp4"
    assert main(["video", "--policy", "reference", "--seconds", "0.3", "--out", str(video),
                 "--width", "160", "--height", "120"]) == 0
    assert video.stat().st_size > 0
    assert f"wrote {video}" in capsys.readouterr().out
