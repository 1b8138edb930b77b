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
    "sweep": "--arms",
    "pretrained": "--json",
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
    summary, episodes = record["summary"], record["episodes"]
    # the summary is of these episodes, on the evaluation seeds (never a training seed)
    assert [e["seed"] for e in episodes] == [1_000_000, 1_000_001]
    assert summary["episodes"] == 2
    assert summary["success_rate"] == sum(e["success"] for e in episodes) / 2
    assert summary["distance_mean"] == pytest.approx(sum(e["distance"] for e in episodes) / 2)
    assert all(1 <= e["steps"] <= 100 for e in episodes)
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


TINY_TRAIN = ["--set", "n_steps=64", "--set", "batch_size=64", "--set", "n_epochs=1",
              "--set", "policy_kwargs.net_arch=[8, 8]", "--set", "max_episode_steps=100",
              "--n-envs", "1", "--no-progress"]


def test_sweep_runs_resumes_and_skips(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sweep = ["sweep", "--seeds", "0", "--arms", "residual", "--env-ids", "BTSLIPWalker7Link-v0",
             "--workers", "1", "--eval-freq", "64", "--eval-episodes", "1",
             "--eval-max-steps", "20", "--out", str(tmp_path), *TINY_TRAIN]
    run = tmp_path / "BTSLIPWalker7Link-v0_residual_s0"
    assert main([*sweep, "--timesteps", "64"]) == 0
    assert json.loads((run / "run.json").read_text())["timesteps"] == 64
    # a larger budget resumes the run; the same budget again leaves it alone
    assert main([*sweep, "--timesteps", "128"]) == 0
    record = json.loads((run / "run.json").read_text())
    assert record["timesteps"] == 128 and len(record["segments"]) == 2
    assert main([*sweep, "--timesteps", "128"]) == 0
    assert json.loads((run / "run.json").read_text()) == record
    table = (tmp_path / "sweep.md").read_text()
    assert "| BTSLIPWalker7Link-v0 | residual | 0 | finished | 128 |" in table
    assert (tmp_path / "sweep.csv").is_file()
    assert f"wrote {tmp_path / 'sweep.csv'}" in capsys.readouterr().out


def test_pretrained_model_lists_loads_and_evaluates(tmp_path: Path, monkeypatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    import numpy as np

    from bipedenv.policies import load_pretrained

    assert main(["train", "--timesteps", "64", "--env-id", "BTSLIPWalker7Link-v0",
                 "--eval-freq", "0", "--out", str(tmp_path / "models" / "tiny"),
                 *TINY_TRAIN]) == 0
    registry = tmp_path / "registry.yml"
    registry.write_text(
        "models:\n  tiny:\n    env_id: BTSLIPWalker7Link-v0\n"
        "    env_kwargs: {action_mode: residual}\n    algo: ppo\n    mode: residual\n"
        "    path: models/tiny\n    description: a 64-step test model\n")
    monkeypatch.setenv("BIPEDENV_PRETRAINED", str(registry))
    capsys.readouterr()
    assert main(["pretrained", "--json"]) == 0
    (entry,) = json.loads(capsys.readouterr().out)
    assert entry["name"] == "tiny" and entry["algo"] == "ppo" and entry["mode"] == "residual"
    assert entry["env_id"] == "BTSLIPWalker7Link-v0"
    assert main(["eval", "--policy", "pretrained:tiny", "--episodes", "1", "--max-steps", "50",
                 "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["env_id"] == "BTSLIPWalker7Link-v0" and record["episodes"][0]["steps"] >= 1
    policy = load_pretrained("tiny")
    env = policy.make_env(max_episode_steps=10)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
    env.close()
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "--policy", "pretrained:nope", "--episodes", "1"])
    assert exit_info.value.code == 2
    assert "valid choices: ['tiny']" in capsys.readouterr().err
