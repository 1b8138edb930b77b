"""The ``bipedenv`` command line: demo, eval, video, bench, bench-speed, train, sweep,
pretrained, curves (``CMD --help``)."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import importlib.util
import inspect
import json
import os
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from bipedenv import argtypes
from bipedenv.argtypes import (
    float_in,
    int_in,
    nonnegative_float,
    one_line,
    positive_int,
    probe_dir,
    probe_file,
    seed_int,
)

# The headless MUJOCO_GL default is set by ``bipedenv/__init__.py``, imported before this module.
os.environ.setdefault("MPLBACKEND", "Agg")

DEMO_SECONDS = 20.0
VIDEO_FPS = 25
# Frames are streamed to the file, so only the per-step traces grow with the length: an hour.
MAX_VIDEO_SECONDS = 3600.0
MAX_VIDEO_STEPS = 360_000
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")
# Env kwargs the video command sets itself from --width/--height.
_VIDEO_KWARGS = ("render_mode", "width", "height")
# Each SubprocVecEnv worker is a process: a typo like 1000 must not fork a thousand.
MAX_N_ENVS = 256
video_seconds = float_in(0.01, MAX_VIDEO_SECONDS)  # >= one 100 Hz env step
pixels = int_in(16, 4096)  # MuJoCo's offscreen buffer; libx264 wants >= 16 px
# numpy's legacy global seed (SB3's set_random_seed) takes 32 bits; the envs get seed + rank.
train_seed = int_in(0, 2**32 - 1 - MAX_N_ENVS)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line on stderr (``bipedenv eval: error: ... (see ... --help)``) and
    exit code 2: the full usage text of a subcommand hides the message in a screenful."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def _models_demo(out: Path) -> int:
    """Build both robots on every terrain kind, render a PNG of each, print a summary."""
    from bipedenv.plots import model_pictures

    print(f"{'robot':<11} {'terrain':<8} {'nq':>3} {'nu':>3} {'mass kg':>8} {'hfield':>10}  png")
    rows = model_pictures(out)
    for r in rows:
        print(f"{r['robot']:<11} {r['kind']:<8} {r['nq']:>3} {r['nu']:>3} "
              f"{r['mass']:>8.2f} {r['hfield']:>10}  {r['path']}")
    print(f"wrote {len(rows)} PNGs to {out}")
    return 0


def _env_parameters() -> list[str]:
    from bipedenv.envs.base import BipedEnv

    return [n for n in inspect.signature(BipedEnv.__init__).parameters if n != "self"]


def _check_env_keys(kwargs: dict[str, Any], option: str,
                    reserved: Sequence[str] = ()) -> None:
    """Unknown env kwargs (and those the command sets itself) named, before any env is built."""
    valid = [n for n in _env_parameters() if n not in reserved]
    for key in kwargs:
        if key in reserved:
            raise ValueError(f"{option}: {key!r} is set by this command's own options")
        if key not in valid:
            raise ValueError(f"{option}: unknown env kwarg {key!r}; valid choices: {valid}")


def _env_error(err: BaseException) -> str:
    # gymnasium.make re-raises the env's error with its kwargs appended: keep the env's words.
    return re.sub(r"\s+was raised from the environment creator.*$", "", one_line(str(err)))


def _preflight(policy: str, env_id: str, kwargs: dict[str, Any], max_steps: int | None,
               seed: int, option: str = "--env-kwargs",
               render: dict[str, Any] | None = None) -> None:
    """Build the env once, reset it with the first seed, load the policy (a model must fit the
    env's spaces) and render one frame when asked: bad kwargs fail here, in milliseconds,
    rather than after a run. Raises ValueError with a one-line message."""
    import gymnasium as gym
    import mujoco

    from bipedenv.evaluation import load_policy, make_env

    _check_env_keys(kwargs, option, reserved=_VIDEO_KWARGS if render else ())
    try:
        env = make_env(env_id, max_episode_steps=max_steps, **kwargs, **(render or {}))
    except (ValueError, TypeError, gym.error.Error) as err:
        raise ValueError(f"{option}: {_env_error(err)}") from None
    except AttributeError as err:
        # gymnasium.make reads render_mode as a string before the env can check it
        raise ValueError(f"{option}: bad value ({err})") from None
    try:
        env.reset(seed=seed)
        load_policy(policy, env)
        if render:
            env.render()
    except (ValueError, TypeError, gym.error.Error, mujoco.FatalError) as err:
        raise ValueError(_env_error(err)) from None
    finally:
        env.close()


def _env_for(policy: str, env_id: str | None, env_kwargs: dict[str, Any]) -> tuple[str, dict]:
    """The env id and kwargs for ``policy``: what it was trained on, then the user's choices."""
    from bipedenv.evaluation import DEFAULT_ENV_ID, policy_env_kwargs

    trained_id, trained = policy_env_kwargs(policy)
    return env_id or trained_id or DEFAULT_ENV_ID, {**trained, **env_kwargs}


@dataclasses.dataclass
class Recording:
    """What a recorded rollout kept: frames and per-step traces."""

    frames: list[Any]
    time: list[float]
    com: list[Any]
    com_velocity: list[Any]
    torques: list[Any]
    grf: list[Any]
    n_frames: int = 0


def _record(policy_spec: str, env_id: str, env_kwargs: dict[str, Any], seed: int,
            max_steps: int, fps: int | None, width: int = 480, height: int = 360,
            on_frame: Callable[[Any], None] | None = None,
            ) -> tuple[Any, Recording, tuple[str, ...]]:
    """One episode of ``policy_spec`` with a frame every 1/fps s (no frames for None) and
    the traces for the figures; returns the episode metrics, the recording, the motor names.
    ``on_frame`` takes each frame as it is rendered (streamed to a video file, so memory does
    not grow with the length); without it the frames are kept in the recording."""
    import numpy as np
    from tqdm import tqdm

    from bipedenv.evaluation import load_policy, make_env, run_episode

    render = {"render_mode": "rgb_array", "width": width, "height": height} if fps else {}
    env = make_env(env_id, max_episode_steps=max_steps, **env_kwargs, **render)
    rec = Recording([], [], [], [], [], [])
    keep = on_frame or rec.frames.append
    try:
        biped = env.unwrapped
        every = max(1, int(round(1.0 / (fps * biped.dt)))) if fps else 0
        policy = load_policy(policy_spec, env)
        bar = tqdm(total=max_steps, desc="rollout", unit="step", mininterval=1.0)

        def on_step(info: dict[str, Any]) -> None:
            bar.update(1)
            rec.time.append(float(info["time"]))
            rec.com.append(np.asarray(info["com"]).copy())
            rec.com_velocity.append(np.asarray(info["com_velocity"]).copy())
            rec.torques.append(biped.data.actuator_force.copy())
            rec.grf.append(np.asarray(info["grf"]).copy())
            if every and len(rec.time) % every == 1 % every:
                keep(env.render())
                rec.n_frames += 1

        metrics = run_episode(env, policy, seed, on_step=on_step)
        bar.close()
        names = tuple(biped.biped.info.actuated_joints)
    finally:
        env.close()
    return metrics, rec, names


def _video_writer(path: Path, fps: int) -> Any:
    """An imageio writer of ``path`` (frames are appended as they are rendered)."""
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    return imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8)


def _walk_demo(out: Path, seconds: float, seed: int) -> int:
    """The 7-link on the thesis terrain with the reference controller, through the env."""
    from bipedenv.plots import demo_figures
    from bipedenv.terrain import thesis_terrain

    steps = int(round(seconds * 100))  # the env's default 100 Hz
    kwargs = {"robot": "seven_link", "terrain": thesis_terrain("seven_link"),
              "action_mode": "residual"}
    video = out / "seven_link_thesis.mp4"
    with _video_writer(video, VIDEO_FPS) as writer:
        metrics, rec, names = _record("reference", "BTSLIPWalker-v0", kwargs, seed, steps,
                                      VIDEO_FPS, on_frame=writer.append_data)
    figures = demo_figures(rec, names, out)
    print(f"seven_link on the thesis terrain, reference controller, {metrics.duration:.1f} s: "
          f"distance {metrics.distance:.2f} m, mean speed {metrics.mean_speed:.2f} m/s, "
          f"success {metrics.success} (fall: {metrics.fall})")
    for path in (video, *figures):
        print(f"wrote {path}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    probe_dir(args.out, "--out")
    if args.models:
        return _models_demo(args.out)
    return _walk_demo(args.out, args.seconds, args.seed)


def _print_summary(label: str, summary: Any) -> None:
    cot = summary.cost_of_transport_mean
    falls = ", ".join(f"{k}: {v}" for k, v in summary.falls.items()) or "none"
    print(f"{label}: success {summary.success_rate:.0%} over {summary.episodes} episodes, "
          f"distance {summary.distance_mean:.2f} ± {summary.distance_std:.2f} m, "
          f"speed {summary.speed_mean:.2f} m/s, cost of transport "
          f"{'-' if cot is None else f'{cot:.2f}'}, falls {falls}")


def _cmd_eval(args: argparse.Namespace) -> int:
    from bipedenv.evaluation import evaluate, summarize

    env_id, kwargs = _env_for(args.policy, args.env_id, argtypes.json_kwargs(args.env_kwargs))
    if args.seed + args.episodes - 1 > argtypes.MAX_SEED:
        raise ValueError(f"--seed + --episodes - 1 must be <= {argtypes.MAX_SEED}")
    if args.out is not None:
        probe_file(args.out, "--out")
    _preflight(args.policy, env_id, kwargs, args.max_steps, args.seed)
    results = evaluate(args.policy, env_id=env_id, episodes=args.episodes, seed=args.seed,
                       env_kwargs=kwargs, max_episode_steps=args.max_steps,
                       progress=not args.json)
    summary = summarize(results)
    record = {"policy": args.policy, "env_id": env_id, "env_kwargs": kwargs,
              "summary": summary.as_dict(), "episodes": [r.as_dict() for r in results]}
    text = json.dumps(record, indent=2, default=str)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    if args.json:
        print(text)
    else:
        for r in results:
            print(f"  seed {r.seed}: success {r.success}, distance {r.distance:.2f} m, "
                  f"speed {r.mean_speed:.2f} m/s, fall {r.fall}")
        _print_summary(f"{args.policy} on {env_id}", summary)
    if args.out is not None:
        print(f"wrote {args.out}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _cmd_video(args: argparse.Namespace) -> int:
    probe_file(args.out, "--out", VIDEO_SUFFIXES)
    env_id, kwargs = _env_for(args.policy, args.env_id, argtypes.json_kwargs(args.env_kwargs))
    steps = int(round(args.seconds * 100)) if args.max_steps is None else args.max_steps
    render = {"render_mode": "rgb_array", "width": args.width, "height": args.height}
    _preflight(args.policy, env_id, kwargs, steps, args.seed, render=render)
    with _video_writer(args.out, args.fps) as writer:
        metrics, rec, _ = _record(args.policy, env_id, kwargs, args.seed, steps, args.fps,
                                  args.width, args.height, on_frame=writer.append_data)
    print(f"{args.policy} on {env_id}: distance {metrics.distance:.2f} m, speed "
          f"{metrics.mean_speed:.2f} m/s, success {metrics.success} (fall: {metrics.fall})")
    print(f"wrote {args.out} ({rec.n_frames} frames at {args.fps} fps)")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from bipedenv import bench

    policies = ([] if args.no_reference else ["reference"]) + list(args.policy)
    if not policies:
        raise ValueError("nothing to benchmark: give --policy or drop --no-reference")
    probe_dir(args.out, "--out")
    if args.ray_address is not None and importlib.util.find_spec("ray") is None:
        raise ValueError("--ray-address needs ray: pip install 'bipedenv[cluster]'")
    if args.quick:
        cells = bench.quick_grid(policies)
    else:
        cells = bench.full_grid(robots=args.robots, families=args.terrains, pushes=args.pushes,
                                policies=policies, seeds=args.seeds,
                                max_episode_steps=args.max_steps)
    if not cells:
        raise ValueError(f"the grid is empty: no policy of {policies} drives a robot of "
                         f"{args.robots}")
    # One env per policy before any cell runs: a model must load and fit its env.
    for policy in dict.fromkeys(c.policy for c in cells):
        cell = next(c for c in cells if c.policy == policy)
        env_id, kwargs = bench.cell_env(cell)
        _preflight(policy, env_id, kwargs, cell.max_episode_steps, cell.seeds[0], "--policy")
    results = bench.run_cells(cells, workers=args.workers, ray_address=args.ray_address,
                              progress=not args.json)
    paths = bench.write_outputs(results, args.out)
    if args.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "episodes_detail"}
                          for r in results], indent=1))
    else:
        print(bench.markdown_table(results), end="")
    for path in paths:
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _cmd_bench_speed(args: argparse.Namespace) -> int:
    from bipedenv import throughput

    return throughput.run(args)


def _check_train(args: argparse.Namespace) -> None:
    """The hyperparameter file, the --set overrides and the env they describe, checked before
    anything is written or trained."""
    import yaml

    from bipedenv.training import apply_overrides, load_hyperparams

    if args.hyperparams is not None:
        argtypes.existing_file(args.hyperparams, "--hyperparams")
    try:
        params = load_hyperparams(args.algo, args.env_id, args.hyperparams)
    except (yaml.YAMLError, TypeError, AttributeError) as err:
        raise ValueError(f"--hyperparams: {args.hyperparams} is not a YAML table keyed by env "
                         f"id: {one_line(str(err))}") from None
    except UnicodeDecodeError as err:
        raise ValueError(f"--hyperparams: {args.hyperparams} is not text: {err}") from None
    try:
        params = apply_overrides(params, args.set)
    except yaml.YAMLError as err:
        raise ValueError(f"--set: a value is not YAML: {one_line(str(err))}") from None
    env_kwargs = params.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"env_kwargs must be a mapping, got {env_kwargs!r}")
    if args.mode is not None:
        env_kwargs = {**env_kwargs, "action_mode": args.mode}
    max_steps = params.get("max_episode_steps")
    if max_steps is None:
        from bipedenv.training import episode_steps

        max_steps = episode_steps(params)[0]  # the yml's TimeLimit env_wrapper
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int)
                                  or max_steps < 1):
        raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_steps!r}")
    _preflight("reference", args.env_id, env_kwargs, max_steps, args.seed, "env_kwargs")
    probe_dir(args.out, "--out")


def _train_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """What train and sweep share: budget, envs, evaluation, checkpoints, threads."""
    return {"timesteps": args.timesteps, "n_envs": args.n_envs,
            "hyperparams": args.hyperparams, "overrides": args.set,
            "eval_freq": args.eval_freq, "eval_episodes": args.eval_episodes,
            "eval_max_steps": args.eval_max_steps, "checkpoint_freq": args.checkpoint_freq,
            "vec_env": args.vec_env, "torch_threads": args.torch_threads}


def _cmd_train(args: argparse.Namespace) -> int:
    from bipedenv.training import read_run, resume, train

    if args.resume is not None:
        read_run(args.resume)  # a train run folder, or a one-line error
        run = resume(args.resume, timesteps=args.timesteps, progress=not args.no_progress,
                     torch_threads=args.torch_threads)
        out = args.resume
    else:
        _check_train(args)
        run = train(algo=args.algo, env_id=args.env_id, mode=args.mode, seed=args.seed,
                    out=args.out, progress=not args.no_progress, **_train_kwargs(args))
        out = args.out
    print(f"trained {run['algo']} ({run['env_kwargs']['action_mode']}) on {run['env_id']} to "
          f"{run['timesteps']} steps in {run['wall_time_s']:.0f} s "
          f"({run['steps_per_s'] or 0:.0f} steps/s without evaluations)")
    print(f"wrote {out} (model.zip, vecnormalize.pkl, best_model.zip, checkpoints/, "
          f"evaluations.csv, run.json{', tb/' if run['tensorboard'] else ''})")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from bipedenv import sweep

    probe_dir(args.out, "--out")
    if args.ray_address is not None and importlib.util.find_spec("ray") is None:
        raise ValueError("--ray-address needs ray: pip install 'bipedenv[cluster]'")
    env_ids = list(args.env_ids or []) + [sweep.env_id_for(r) for r in args.robots or []]
    if not env_ids:
        env_ids = [sweep.env_id_for(r) for r in sweep.ROBOTS]
    runs = sweep.plan(env_ids, args.arms, args.seeds, args.out, **_train_kwargs(args))
    rows = sweep.run_sweep(runs, workers=args.workers, ray_address=args.ray_address,
                           progress=not args.no_progress)
    paths = sweep.write_table(rows, args.out)
    print(sweep.markdown_table(rows), end="")
    for path in paths:
        print(f"wrote {path}")
    return 0


def _cmd_pretrained(args: argparse.Namespace) -> int:
    from bipedenv.policies import pretrained_models

    models = [m.as_dict() for m in pretrained_models().values()]
    if args.json:
        print(json.dumps(models, indent=2))
        return 0
    if not models:
        print("no pretrained models in the registry")
    for m in models:
        print(f"{m['name']}: {m['algo']} {m['mode']} on {m['env_id']} "
              f"{json.dumps(m['env_kwargs'])} - {m['description']}")
    return 0


def _cmd_curves(args: argparse.Namespace) -> int:
    from matplotlib.backend_bases import FigureCanvasBase

    from bipedenv.training import learning_curve, plot_learning_curves

    probe_file(args.out, "--out", [f".{k}" for k in FigureCanvasBase.get_supported_filetypes()])
    groups: dict[str, list[str]] = {}
    for item in args.runs:
        label, sep, folder = item.partition("=")
        if not sep or not label or not folder:
            raise ValueError(f"--runs takes LABEL=RUN_DIR items, got {item!r}")
        try:
            learning_curve(folder)
        except (KeyError, TypeError) as err:
            raise ValueError(f"--runs: {folder}/evaluations.csv lacks column {err}") from None
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise ValueError(f"--runs: cannot read {folder}/evaluations.csv: {err}") from None
        groups.setdefault(label, []).append(folder)
    path = plot_learning_curves(groups, args.out, reference=args.reference)
    print(f"wrote {path}")
    return 0


def _training_options(parser: argparse.ArgumentParser) -> None:
    """The options train and sweep share."""
    from bipedenv.training import (
        CHECKPOINT_FREQ,
        DEFAULT_VEC_ENV,
        EVAL_EPISODES,
        EVAL_FREQ,
        EVAL_MAX_STEPS,
        VEC_ENVS,
    )

    parser.add_argument("--timesteps", type=positive_int, default=None,
                        help="budget (default: n_timesteps)")
    parser.add_argument("--n-envs", type=int_in(1, MAX_N_ENVS), default=None,
                        help=f"parallel envs (default: the yml's n_envs; at most {MAX_N_ENVS})")
    parser.add_argument("--vec-env", choices=VEC_ENVS, default=DEFAULT_VEC_ENV,
                        help="how the envs step (default %(default)s): batched (bipedenv's "
                        "batched vector env, in-process), dummy (SB3's DummyVecEnv, in-process), "
                        "subproc (one process each)")
    parser.add_argument("--torch-threads", type=int_in(0, 256), default=1,
                        help="torch (and OMP/MKL) threads per run (default 1: fastest for "
                        "these MLPs; 0 leaves torch's default)")
    parser.add_argument("--hyperparams", type=Path, default=None,
                        help="a yml file to use instead")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a hyperparameter (dotted keys, YAML values), e.g. "
                        "env_kwargs.residual_scale=0.3; repeatable")
    parser.add_argument("--eval-freq", type=int_in(0), default=EVAL_FREQ,
                        help=f"steps between validation evaluations (default {EVAL_FREQ}; "
                        "0: none)")
    parser.add_argument("--eval-episodes", type=positive_int, default=EVAL_EPISODES,
                        help=f"validation episodes per evaluation (default {EVAL_EPISODES})")
    parser.add_argument("--eval-max-steps", type=positive_int, default=EVAL_MAX_STEPS,
                        help=f"validation episode length (default {EVAL_MAX_STEPS})")
    parser.add_argument("--checkpoint-freq", type=positive_int, default=CHECKPOINT_FREQ,
                        help=f"steps between checkpoints (default {CHECKPOINT_FREQ})")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    import bipedenv
    from bipedenv.bench import FAMILIES, PUSHES_NS, SEEDS
    from bipedenv.bench import MAX_STEPS as BENCH_STEPS
    from bipedenv.evaluation import DEFAULT_ENV_ID
    from bipedenv.models import ROBOTS
    from bipedenv.sweep import ARMS as SWEEP_ARMS
    from bipedenv.training import ALGOS, EVAL_SEED, MODES

    env_ids = sorted(bipedenv.ENV_IDS)
    parser = _Parser(prog="bipedenv", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="walk the 7-link on the thesis terrain: video, figures",
                          description="The 7-link robot walks the thesis terrain with the "
                          "reference controller through the env; writes an mp4 and figures "
                          "(CoM height and speed, torques, GRF) and prints distance, speed and "
                          "success. --models renders both robots on every terrain instead.")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    demo.add_argument("--seconds", type=video_seconds, default=DEMO_SECONDS,
                      help=f"walk duration (s, 0.01 to {MAX_VIDEO_SECONDS:g})")
    demo.add_argument("--seed", type=seed_int, default=0, help="episode seed")
    demo.add_argument("--models", action="store_true",
                      help="render both robots on every terrain (PNGs) instead of walking")
    demo.set_defaults(func=_cmd_demo)

    policy_help = ("'reference' (the analytical controller), a trained model PATH.zip or "
                   "pretrained:NAME (bipedenv pretrained)")
    env_help = ("env id (default: the model's, or the 7-link flat env for the reference); "
                f"choices: {', '.join(env_ids)}")
    kwargs_help = ('JSON object of env kwargs over the model\'s, e.g. \'{"terrain": "rough", '
                   '"terrain_kwargs": {"amplitude": 0.04}}\'')

    ev = sub.add_parser("eval", help="evaluate a policy: success, distance, speed, CoT, falls")
    ev.add_argument("--policy", default="reference", help=policy_help)
    ev.add_argument("--env-id", choices=env_ids, default=None, metavar="ENV_ID", help=env_help)
    ev.add_argument("--env-kwargs", default=None, help=kwargs_help)
    ev.add_argument("--episodes", type=positive_int, default=10, help="number of episodes")
    ev.add_argument("--seed", type=seed_int, default=EVAL_SEED,
                    help=f"first episode seed (default {EVAL_SEED}: not a training seed)")
    ev.add_argument("--max-steps", type=positive_int, default=None,
                    help="episode length in env steps (default: the env's 2000 = 20 s)")
    ev.add_argument("--json", action="store_true", help="print JSON instead of text")
    ev.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    ev.set_defaults(func=_cmd_eval)

    video = sub.add_parser("video", help="render a rollout of a policy to an mp4")
    video.add_argument("--policy", default="reference", help=policy_help)
    video.add_argument("--out", type=Path, default=Path("out/video.mp4"), help="mp4 file")
    video.add_argument("--env-id", choices=env_ids, default=None, metavar="ENV_ID",
                       help=env_help)
    video.add_argument("--env-kwargs", default=None, help=kwargs_help)
    video.add_argument("--seconds", type=video_seconds, default=10.0,
                       help=f"rollout length (s, 0.01 to {MAX_VIDEO_SECONDS:g})")
    video.add_argument("--max-steps", type=int_in(1, MAX_VIDEO_STEPS), default=None,
                       help="rollout length in env steps (overrides --seconds)")
    video.add_argument("--seed", type=seed_int, default=0, help="episode seed")
    video.add_argument("--fps", type=int_in(1, 1000), default=VIDEO_FPS,
                       help="video frame rate (1 to 1000)")
    video.add_argument("--width", type=pixels, default=480, help="frame width (px, 16 to 4096)")
    video.add_argument("--height", type=pixels, default=360,
                       help="frame height (px, 16 to 4096)")
    video.set_defaults(func=_cmd_video)

    be = sub.add_parser("bench", help="benchmark grid: robots x terrains x pushes x policies",
                        description="Runs every cell of the grid (in parallel) and writes "
                        "results.csv, results.json, results.md and success heat maps.")
    be.add_argument("--quick", action="store_true", help="a small grid (seconds)")
    be.add_argument("--json", action="store_true", help="print JSON instead of the table")
    be.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    be.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                    help="local worker processes (default: one per CPU; 1 runs in-process)")
    be.add_argument("--ray-address", default=None,
                    help="run the cells on this Ray cluster ('auto', 'ray://host:10001', or "
                    "'local' to start one); needs pip install 'bipedenv[cluster]'")
    be.add_argument("--policy", action="append", default=[],
                    help="a trained model PATH.zip to add (repeatable; run on its own robot)")
    be.add_argument("--no-reference", action="store_true", help="leave the reference out")
    be.add_argument("--robots", nargs="+", choices=ROBOTS, default=list(ROBOTS))
    be.add_argument("--terrains", nargs="+", choices=FAMILIES, default=list(FAMILIES))
    be.add_argument("--pushes", nargs="+", type=nonnegative_float, default=list(PUSHES_NS),
                    help="backward push impulses on the trunk (N s; 0 = no push)")
    be.add_argument("--seeds", type=positive_int, default=SEEDS,
                    help="episodes (seeds) per cell")
    be.add_argument("--max-steps", type=positive_int, default=BENCH_STEPS,
                    help="episode length in env steps (100 per second)")
    be.set_defaults(func=_cmd_bench)

    sp = sub.add_parser("bench-speed", help="env throughput vs raw mj_step and Walker2d-v5",
                        description="Env, controller, vector-env and mujoco.rollout rates in "
                        "one run, as ratios to raw mj_step on the same model; ends with the "
                        "throughput targets, met or not.")
    from bipedenv.throughput import add_arguments as speed_arguments

    speed_arguments(sp)
    sp.set_defaults(func=_cmd_bench_speed)

    tr = sub.add_parser("train", help="train PPO/SAC, residual on the reference or raw torque",
                        description="Hyperparameters from bipedenv/hyperparams/{algo}.yml by env "
                        "id (or --hyperparams), overridden by the flags and --set. Torch runs "
                        "--torch-threads threads and the envs step in-process (--vec-env).")
    tr.add_argument("--algo", choices=ALGOS, default="ppo")
    tr.add_argument("--mode", choices=MODES, default=None,
                    help="action mode (default: the yml's env_kwargs, residual)")
    tr.add_argument("--env-id", choices=env_ids, default=DEFAULT_ENV_ID, metavar="ENV_ID",
                    help=f"choices: {', '.join(env_ids)}")
    tr.add_argument("--seed", type=train_seed, default=0)
    tr.add_argument("--out", type=Path, default=Path("runs/ppo"), help="output folder")
    tr.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                    help="continue this run from its newest checkpoint (step count, "
                    "VecNormalize statistics, SAC replay buffer) to --timesteps or its budget; "
                    "its run.json supplies every other setting")
    _training_options(tr)
    tr.set_defaults(func=_cmd_train)

    sw = sub.add_parser("sweep", help="train env ids x arms x seeds, resumable, one table",
                        description="One run per env id x arm x seed in OUT/<env_id>_<arm>_s<seed>"
                        " on local processes (--workers) or a Ray cluster (--ray-address); "
                        "re-running skips finished runs and resumes unfinished ones; writes "
                        "sweep.csv and sweep.md.")
    sw.add_argument("--seeds", nargs="+", type=train_seed, default=[0, 1, 2, 3, 4])
    sw.add_argument("--arms", nargs="+", choices=list(SWEEP_ARMS), default=["residual"],
                    help="residual/torque/command: PPO in that action mode; sac: residual SAC")
    sw.add_argument("--robots", nargs="+", choices=ROBOTS, default=None,
                    help="train each robot's push task (its flat env until that is registered)")
    sw.add_argument("--env-ids", nargs="+", choices=env_ids, default=None, metavar="ENV_ID",
                    help="env ids to train on (with --robots: both); default: both robots")
    sw.add_argument("--out", type=Path, default=Path("runs/sweep"), help="root folder")
    sw.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                    help="local worker processes, one run each (default: one per CPU)")
    sw.add_argument("--ray-address", default=None,
                    help="run on this Ray cluster ('auto', 'ray://host:10001', 'local')")
    _training_options(sw)
    sw.set_defaults(func=_cmd_sweep)

    pt = sub.add_parser("pretrained", help="list the pretrained models (eval --policy "
                        "pretrained:NAME)")
    pt.add_argument("--json", action="store_true", help="print JSON instead of text")
    pt.set_defaults(func=_cmd_pretrained)

    cu = sub.add_parser("curves", help="plot learning curves (evaluations.csv) of train runs")
    cu.add_argument("--runs", nargs="+", required=True, metavar="LABEL=RUN_DIR",
                    help="run folders by label; runs with the same label are averaged")
    cu.add_argument("--out", type=Path, default=Path("out/learning_curves.png"), help="figure")
    cu.add_argument("--reference", type=float_in(0.0, 1.0), default=None,
                    help="the reference controller's success rate, drawn as a line")
    cu.set_defaults(func=_cmd_curves)
    return parser


def work_entry_points() -> list[tuple[Any, str]]:
    """(owner, attribute) of every function where a subcommand's work begins. Every bad
    argument must be refused before any of them runs: tests/test_cli_errors.py,
    tests/test_fuzz_cli.py and benchmarks/reliability.py replace them to check that, from
    this one list."""
    import bipedenv.bench
    import bipedenv.evaluation
    import bipedenv.sweep
    import bipedenv.throughput
    import bipedenv.training

    return [(bipedenv.evaluation, "evaluate"), (bipedenv.bench, "run_cells"),
            (bipedenv.training, "train"), (bipedenv.training, "resume"),
            (bipedenv.sweep, "run_sweep"), (bipedenv.training, "plot_learning_curves"),
            (bipedenv.throughput, "run"), (sys.modules[__name__], "_record"),
            (sys.modules[__name__], "_walk_demo"), (sys.modules[__name__], "_models_demo")]


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    for item in argv:
        # Python 3.11's argparse drops a '--' value ('--episodes=--') before the type check
        # and hands the command an empty list.
        if item.startswith("--") and item.endswith("=--"):
            parser.error(f"argument {item[:-3]}: expected one argument, got '--'")
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as err:
        # The subcommand's name leads the one line, as for argparse's own errors.
        prog = f"{parser.prog} {args.command}"
        parser.exit(2, f"{prog}: error: {one_line(str(err))} (see {prog} --help)\n")
    except BrokenPipeError:
        # The reader went away (`bipedenv pretrained --json | head`): exit quietly as other
        # Unix tools do; stdout goes to devnull so the interpreter's final flush cannot raise.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, the shell's code for a process a closed pipe ended


if __name__ == "__main__":
    sys.exit(main())
