"""Every bad command-line input is one line on stderr and exit code 2, found before any work:
the functions that do the work (evaluation, rollout, grid, training, plotting) are replaced by
ones that fail the test if they are reached."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bipedenv import cli
from bipedenv.cli import main


class WorkStarted(AssertionError):
    pass


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise WorkStarted("the command started its work before rejecting the input")

    for owner, name in cli.work_entry_points():
        monkeypatch.setattr(owner, name, refuse)


def usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``bipedenv argv``; assert exit code 2 and one line on stderr, nothing on stdout;
    return that line."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"bipedenv {argv[0]}: error: "), lines[0]
    assert "Traceback" not in captured.err
    return lines[0]


# (argv, a phrase the message must contain): the cases first, then the rest of the
# options of every subcommand.
CASES: list[tuple[list[str], str]] = [
    (["eval", "--env-kwargs", '{"foo": 1}'], "unknown env kwarg 'foo'"),
    (["eval", "--env-kwargs", '{"terrain_kwargs": 3}'], "terrain_kwargs must be a JSON object"),
    (["eval", "--env-kwargs", '{"terrain_kwargs": [1, 2]}'], "terrain_kwargs must be a JSON"),
    (["eval", "--env-kwargs", "[1]"], "must be a JSON object"),
    (["eval", "--env-kwargs", "{not json"], "must be a JSON object"),
    (["eval", "--env-kwargs", '{"terrain": "lava"}'], "unknown terrain 'lava'"),
    (["eval", "--env-kwargs", '{"robot": "three_link"}'], "three_link"),
    (["eval", "--env-kwargs", '{"action_mode": "position"}'], "position"),
    (["eval", "--env-kwargs", '{"render_mode": 1}'], "--env-kwargs: unknown render_mode 1"),
    (["eval", "--episodes", "0"], "--episodes: must be an integer >= 1"),
    (["eval", "--episodes", "2.5"], "--episodes: must be an integer"),
    (["eval", "--seed", "-1"], "--seed: must be an integer in [0,"),
    (["eval", "--seed", "9223372036854775807", "--episodes", "2"], "--seed + --episodes"),
    (["eval", "--max-steps", "0"], "--max-steps: must be an integer >= 1"),
    (["eval", "--max-steps", "nan"], "--max-steps: must be an integer"),
    (["eval", "--policy", "nonsense"], "'reference' or a path"),
    (["eval", "--policy", "missing.zip"], "no model file"),
    (["eval", "--env-id", "Walker2d-v5"], "invalid choice"),
    (["video", "--fps", "-5"], "--fps: must be an integer in [1, 1000]"),
    (["video", "--fps", "0"], "--fps: must be an integer in [1, 1000]"),
    (["video", "--width", "0"], "--width: must be an integer in [16, 4096]"),
    (["video", "--height", "100000"], "--height: must be an integer in [16, 4096]"),
    (["video", "--seconds", "-1"], "--seconds: must be a number in [0.01, 3600]"),
    (["video", "--seconds", "inf"], "--seconds: must be a finite number"),
    (["video", "--seconds", "0.001"], "--seconds: must be a number in [0.01, 3600]"),
    (["video", "--max-steps", "0"], "--max-steps: must be an integer in [1,"),
    (["video", "--seed", "x"], "--seed: must be an integer"),
    (["video", "--env-kwargs", '{"width": 3}'], "'width' is set by this command"),
    (["video", "--env-kwargs", '{"render_mode": "human"}'], "'render_mode' is set by"),
    (["bench", "--pushes", "nan"], "--pushes: must be a finite number"),
    (["bench", "--pushes", "0", "-10"], "--pushes: must be a number >= 0"),
    (["bench", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["bench", "--seeds", "0"], "--seeds: must be an integer >= 1"),
    (["bench", "--max-steps", "-3"], "--max-steps: must be an integer >= 1"),
    (["bench", "--robots", "three_link"], "invalid choice"),
    (["bench", "--terrains", "lava"], "invalid choice"),
    (["bench", "--no-reference"], "nothing to benchmark"),
    (["bench", "--policy", "missing.zip", "--no-reference"], "no model file"),
    (["bench-speed", "--seconds", "inf"], "--seconds: must be a finite number"),
    (["bench-speed", "--seconds", "0"], "--seconds: must be a number in [0.01, 3600]"),
    (["bench-speed", "--rounds", "0"], "--rounds: must be an integer in [1, 1000]"),
    (["bench-speed", "--robot", "three_link"], "invalid choice"),
    (["train", "--hyperparams", "missing.yml"], "--hyperparams: no such file"),
    (["train", "--timesteps", "0"], "--timesteps: must be an integer >= 1"),
    (["train", "--n-envs", "100000"], "--n-envs: must be an integer in [1, 256]"),
    (["train", "--seed", "-3"], "--seed: must be an integer in [0,"),
    (["train", "--eval-freq", "-1"], "--eval-freq: must be an integer >= 0"),
    (["train", "--torch-threads", "300"], "--torch-threads: must be an integer in [0, 256]"),
    (["train", "--resume", "no_such_run"], "not a bipedenv train run folder"),
    (["train", "--vec-env", "threads"], "invalid choice"),
    (["sweep", "--seeds", "-1"], "--seeds: must be an integer in [0,"),
    (["sweep", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["sweep", "--arms", "nonsense"], "invalid choice"),
    (["eval", "--policy", "pretrained:nosuch"], "unknown pretrained model 'nosuch'"),
    (["train", "--eval-episodes", "-1"], "--eval-episodes: must be an integer >= 1"),
    (["train", "--eval-max-steps", "0"], "--eval-max-steps: must be an integer >= 1"),
    (["train", "--checkpoint-freq", "0"], "--checkpoint-freq: must be an integer >= 1"),
    (["train", "--algo", "dqn"], "invalid choice"),
    (["train", "--mode", "position"], "invalid choice"),
    (["train", "--set", "noequals"], "override must be key=value"),
    (["train", "--set", "a=["], "--set: a value is not YAML"),
    (["train", "--set", "env_kwargs.foo=1"], "unknown env kwarg 'foo'"),
    (["train", "--set", "env_kwargs=3"], "env_kwargs must be a mapping"),
    (["train", "--set", "max_episode_steps=0"], "max_episode_steps must be an integer >= 1"),
    (["train", "--set", "env_kwargs.terrain=lava"], "unknown terrain 'lava'"),
    (["curves", "--runs", "nolabel"], "LABEL=RUN_DIR"),
    (["curves", "--runs", "a="], "LABEL=RUN_DIR"),
    (["curves", "--runs", "a=missing_run"], "no evaluations.csv"),
    (["curves", "--runs", "a=x", "--reference", "2"], "--reference: must be a number in [0, 1]"),
    (["curves", "--runs", "a=x", "--out", "curves.xyz"], "--out: curves.xyz must end in"),
    (["demo", "--seconds", "-1"], "--seconds: must be a number in [0.01, 3600]"),
    (["demo", "--seed", "-1"], "--seed: must be an integer in [0,"),
]


@pytest.mark.parametrize(("argv", "phrase"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], phrase: str, no_work: None,
                                          tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)  # relative paths (missing.zip, out/...) stay in tmp_path
    assert phrase in usage_error(argv, capsys)


@pytest.mark.parametrize("command", ["eval", "video", "bench", "train", "sweep", "demo",
                                     "curves"])
def test_unwritable_out_is_found_before_the_work(command: str, no_work: None, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    # a path under a plain file cannot be created, whoever runs the test (root included)
    folder = blocker / "sub"
    out = {"eval": folder / "r.json", "video": folder / "v.mp4",
           "curves": folder / "c.png"}.get(command, folder)
    argv = [command, "--out", str(out)]
    if command == "curves":
        run = tmp_path / "run"
        run.mkdir()
        (run / "evaluations.csv").write_text("timesteps,success_rate,distance_mean,speed_mean,"
                                             "return_mean,falls\n0,0.5,1.0,0.5,10.0,{}\n")
        argv += ["--runs", f"a={run}"]
    message = usage_error(argv, capsys)
    assert "--out" in message and str(blocker) in message


def test_out_that_is_a_folder_is_rejected(no_work: None, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "x.mp4").mkdir()
    assert "is a folder, not a file" in usage_error(
        ["video", "--out", str(tmp_path / "x.mp4")], capsys)


def test_hyperparams_that_are_not_a_table(no_work: None, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yml"
    bad.write_text("a: [\n")
    assert "is not a YAML table" in usage_error(["train", "--hyperparams", str(bad)], capsys)
    bad.write_text("- 1\n- 2\n")
    assert "no ppo hyperparameters for env id" in usage_error(
        ["train", "--hyperparams", str(bad)], capsys)
    assert "is not a file" in usage_error(["train", "--hyperparams", str(tmp_path)], capsys)


def test_curves_with_a_broken_csv(no_work: None, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "evaluations.csv").write_text("timesteps,oops\n1,2\n")
    message = usage_error(["curves", "--runs", f"a={tmp_path}",
                           "--out", str(tmp_path / "c.png")], capsys)
    assert "lacks column" in message


def test_a_model_that_is_not_a_zip(no_work: None, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    fake = tmp_path / "model.zip"
    fake.write_text("not a zip")
    assert "is not a Stable-Baselines3 model zip" in usage_error(
        ["eval", "--policy", str(fake)], capsys)
    assert "is not a Stable-Baselines3 model zip" in usage_error(
        ["bench", "--policy", str(fake), "--out", str(tmp_path / "b")], capsys)


def test_env_kwargs_the_env_rejects_are_found_by_building_it(
        no_work: None, capsys: pytest.CaptureFixture[str]) -> None:
    # valid keys, values the env's own checks refuse: the preflight build reports them
    message = usage_error(["eval", "--env-kwargs", json.dumps({"frame_skip": 0})], capsys)
    assert "frame_skip" in message
    assert "was raised from the environment creator" not in message


def test_good_input_reaches_the_work(no_work: None, tmp_path: Path) -> None:
    """The checks pass valid input on: the work function is reached (and refuses here)."""
    with pytest.raises(WorkStarted):
        main(["eval", "--episodes", "1", "--max-steps", "5", "--out", str(tmp_path / "r.json"),
              "--env-kwargs", '{"terrain": "rough", "terrain_kwargs": {"amplitude": 0.01}}'])
    with pytest.raises(WorkStarted):
        main(["video", "--seconds", "0.05", "--width", "64", "--height", "48",
              "--out", str(tmp_path / "v.mp4")])
    with pytest.raises(WorkStarted):
        main(["bench", "--quick", "--workers", "1", "--out", str(tmp_path / "bench")])
    assert (tmp_path / "bench").is_dir() and not any((tmp_path / "bench").iterdir())


def test_a_closed_output_pipe_ends_the_command_quietly() -> None:
    """`bipedenv pretrained --json | head -1`: the reader is gone before the command writes;
    it exits with 128 + SIGPIPE and no traceback, as Unix tools do."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "bipedenv.cli", "pretrained", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # nobody reads: the command's write meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
