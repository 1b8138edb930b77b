"""Reliability table: a fixed, seeded list of bad inputs and physics faults, and what each did.

    python benchmarks/reliability.py            # prints the markdown table
    python benchmarks/reliability.py --write    # and updates docs/reliability.md

Cases by kind (no randomness beyond fixed seeds, so a rerun on the same code gives the same
table):

- **env kwargs**: every keyword argument of the env with a list of bad values (NaN, inf, huge,
  negative, text, wrong container, bool), the terrain kwargs of every terrain, and a few
  values per env id; built, reset and stepped 3 times;
- **actions**: NaN, inf, wrong shapes, complex, bool, text, object and huge actions for every
  env id and action mode;
- **physics faults**: blown-up velocities and positions, NaN state, huge pushes, a huge
  physics step, huge friction and motor strength, for both robots and modes, 60 steps;
- **copies/pickles**: ``copy.deepcopy`` and a pickle round trip mid-episode for every id and
  mode; the copy and the original must give identical futures;
- **CLI arguments**: bad values of every option of every subcommand, run in-process with the
  work functions replaced by a stub (a bad input must be refused before any work).

Outcomes: **clear error** (``ValueError``/``TypeError`` naming the argument, or for the CLI
exit code 2 with one line on stderr), **unclear error** (the right exception types without the
argument's name), **sim_unstable** (the episode ended with ``fall == "sim_unstable"``), **ran
fine** (accepted; finite observations in their space and finite rewards, the episode going on
or ending in an ordinary fall; a copy gave the same future; a CLI input reached the work),
**diverged** (a copy's future differed), **crash** (any other exception, a traceback, a
non-finite or out-of-space observation, a hang past 60 s).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import math
import pickle
import re
import signal
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import bipedenv
from bipedenv.envs.base import BipedEnv
from bipedenv.robots import ROBOTS

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reliability.md"
KINDS = ("env kwargs", "actions", "physics faults", "copies/pickles", "CLI arguments")
OUTCOMES = ("clear error", "unclear error", "sim_unstable", "ran fine", "diverged", "crash")
TIMEOUT_S = 60

# Bad values tried for every env keyword argument.
BAD_VALUES: tuple[Any, ...] = (math.nan, math.inf, -1e300, 1e300, -1, "1", [1, 2, 3],
                               {"a": 1}, True, None)
TERRAIN_KWARGS: dict[str, tuple[str, ...]] = {
    "rough": ("amplitude", "correlation_length", "seed", "start", "length", "ramp"),
    "thesis": ("amplitude", "start", "length"),
    "steps": ("height", "length", "start", "n_steps"),
    "slope": ("degrees", "start"),
}
TERRAIN_BAD: tuple[Any, ...] = (math.nan, -1.0, 1e9, "x", 2.5, None)


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def stop(signum: int, frame: Any) -> None:
        raise TimeoutError(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _named(err: BaseException, names: tuple[str, ...]) -> str:
    # gymnasium.make appends the kwargs to a TypeError: judge the env's own words only
    text = re.sub(r"\s+was raised from the environment creator.*$", "",
                  " ".join(str(err).split()))
    # an argument is named by its name, in words ('push body'), or in the singular ('push')
    aliases = {alias for n in names
               for alias in (n, n.replace("_", " "), n[:-2] if n.endswith("es") else n)}
    return "clear error" if any(a in text for a in aliases) else "unclear error"


def _steps_ok(env: gym.Env, steps: int, action: Callable[[], Any]) -> str:
    """Step ``env``; 'sim_unstable', 'ran fine', or 'crash: ...' for a bad observation."""
    space = env.observation_space
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(action())
        if not (np.all(np.isfinite(obs)) and space.contains(obs) and math.isfinite(reward)):
            return "crash: non-finite or out-of-space observation/reward"
        if terminated or truncated:
            return "sim_unstable" if info.get("fall") == "sim_unstable" else "ran fine"
    return "ran fine"


def run_case(fn: Callable[[], str]) -> str:
    """The case's outcome; an exception it did not classify is a crash."""
    try:
        with time_limit(TIMEOUT_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn()
    except TimeoutError as err:
        return f"crash: {err}"
    except Exception as err:  # noqa: BLE001  (the table counts what escaped)
        return f"crash: {type(err).__name__}: {' '.join(str(err).split())[:150]}"


# --- env kwargs ---------------------------------------------------------------------------
def _kwargs_case(env_id: str, kwargs: dict[str, Any], names: tuple[str, ...]) -> Callable[[], str]:
    def case() -> str:
        try:
            env = gym.make(env_id, **kwargs)
        except (ValueError, TypeError) as err:
            return _named(err, names)
        try:
            env.reset(seed=0)
            zero = np.zeros(env.action_space.shape)
            return _steps_ok(env, 3, lambda: zero)
        except (ValueError, TypeError) as err:
            # refused at reset or step rather than construction: late, but named or not
            return _named(err, names)
        finally:
            env.close()
    return case


def env_kwargs_cases() -> list[tuple[str, Callable[[], str]]]:
    import inspect

    params = [n for n in inspect.signature(BipedEnv.__init__).parameters if n != "self"]
    cases = []
    for name in params:
        for value in BAD_VALUES:
            # a dict's own keys are the entries an error should name
            names = (name, *value) if isinstance(value, dict) else (name,)
            cases.append((f"BTSLIPWalker-v0 {name}={value!r}",
                          _kwargs_case("BTSLIPWalker-v0", {name: value}, names)))
    for terrain, names in TERRAIN_KWARGS.items():
        for name in names:
            for value in TERRAIN_BAD:
                kw = {"terrain": terrain, "terrain_kwargs": {name: value}}
                cases.append((f"terrain {terrain} {name}={value!r}",
                              _kwargs_case("BTSLIPWalker-v0", kw, (name,))))
    for env_id in sorted(bipedenv.ENV_IDS):
        for kw in ({"friction": math.nan}, {"residual_scale": "0.2"}, {"frame_skip": 0},
                   {"healthy_pitch_range": (1, 2, 3)}, {"pushes": [{"time": 1.0}]},
                   {"exclude_x_position": "False"}, {"bogus": 1}):
            name = next(iter(kw))
            cases.append((f"{env_id} {kw}", _kwargs_case(env_id, kw, (name,))))
    return cases


# --- actions ------------------------------------------------------------------------------
BAD_ACTIONS: tuple[tuple[str, Callable[[int], Any]], ...] = (
    ("nan", lambda n: np.full(n, np.nan)),
    ("inf", lambda n: np.full(n, np.inf)),
    ("-inf in one entry", lambda n: np.r_[-np.inf, np.zeros(n - 1)]),
    ("huge finite", lambda n: np.full(n, 1e300)),
    ("too short", lambda n: np.zeros(n - 1)),
    ("too long", lambda n: np.zeros(n + 1)),
    ("2-d", lambda n: np.zeros((1, n))),
    ("scalar", lambda n: 0.0),
    ("complex", lambda n: np.zeros(n, dtype=complex) + 1j),
    ("bool", lambda n: np.ones(n, dtype=bool)),
    ("text", lambda n: ["a"] * n),
    ("None", lambda n: None),
    ("object array", lambda n: np.array([object()] * n)),
    ("python list in range", lambda n: [0.5] * n),
)


def action_cases() -> list[tuple[str, Callable[[], str]]]:
    cases = []
    for env_id in sorted(bipedenv.ENV_IDS):
        for mode in ("torque", "residual"):
            for label, make in BAD_ACTIONS:
                def case(env_id: str = env_id, mode: str = mode,
                         make: Callable[[int], Any] = make) -> str:
                    env = gym.make(env_id, action_mode=mode)
                    try:
                        env.reset(seed=0)
                        action = make(env.action_space.shape[0])
                        try:
                            return _steps_ok(env, 3, lambda: action)
                        except (ValueError, TypeError) as err:
                            return _named(err, ("action",))
                    finally:
                        env.close()
                cases.append((f"{env_id} {mode} action {label}", case))
    return cases


# --- physics faults -----------------------------------------------------------------------
def _fault(robot: str, mode: str, kwargs: dict[str, Any],
           poke: Callable[[BipedEnv], None] | None) -> Callable[[], str]:
    def case() -> str:
        try:
            env = gym.make("BTSLIPWalker-v0", robot=robot, action_mode=mode, **kwargs)
        except (ValueError, TypeError) as err:  # refused before any physics ran
            return _named(err, tuple(kwargs))
        try:
            env.reset(seed=0)
            if poke is not None:
                poke(env.unwrapped)
            zero = np.zeros(env.action_space.shape)
            return _steps_ok(env, 60, lambda: zero)
        finally:
            env.close()
    return case


def _set(attr: str, value: float) -> Callable[[BipedEnv], None]:
    def poke(base: BipedEnv) -> None:
        getattr(base.data, attr)[:] = value
    return poke


def _timestep(base: BipedEnv) -> None:
    base.model.opt.timestep = 1.0


FAULTS: tuple[tuple[str, dict[str, Any], Callable[[BipedEnv], None] | None], ...] = (
    ("qvel = 1e6", {}, _set("qvel", 1e6)),
    ("qvel = 1e30", {}, _set("qvel", 1e30)),
    ("qpos = NaN", {}, _set("qpos", math.nan)),
    ("qvel = inf", {}, _set("qvel", math.inf)),
    ("push 1e7 N (over the bound)", {"pushes": [{"time": 0.02, "force": (1e7, 0.0),
                                                 "duration": 0.05}]}, None),
    ("push 1e4 N forward (the bound)", {"pushes": [{"time": 0.02, "force": (1e4, 0.0),
                                                    "duration": 0.5}]}, None),
    ("push 1e4 N upward (the bound)", {"pushes": [{"time": 0.02, "force": (0.0, 1e4),
                                                   "duration": 0.5}]}, None),
    ("physics step 1 s", {}, _timestep),
    ("friction 10 (the bound)", {"friction": 10.0}, None),
    ("friction 1e6 (over the bound)", {"friction": 1e6}, None),
    ("motor strength x2 (range bound)", {"motor_strength_range": (2.0, 2.0)}, None),
    ("mass scale x0.1", {"mass_scale_range": (0.1, 0.1)}, None),
    ("joint speeds 500 rad/s", {}, lambda b: b.data.qvel.__setitem__(slice(3, None), 500.0)),
    ("xfrc on trunk 1e9", {}, lambda b: b.data.xfrc_applied.__setitem__(
        (b.model.body("trunk").id, 0), 1e9)),
)


def physics_cases() -> list[tuple[str, Callable[[], str]]]:
    return [(f"{robot} {mode} {label}", _fault(robot, mode, kwargs, poke))
            # sorted: the case order the report has always had (5-link first)
            for robot in sorted(ROBOTS) for mode in ("torque", "residual")
            for label, kwargs, poke in FAULTS]


# --- copies and pickles -------------------------------------------------------------------
def _copy_case(env_id: str, mode: str, how: str) -> Callable[[], str]:
    def future(env: gym.Env, seed: int) -> list[Any]:
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(40):
            obs, reward, terminated, truncated, _ = env.step(
                rng.uniform(-0.3, 0.3, env.action_space.shape))
            out.append((obs.copy(), reward, terminated, truncated))
            if terminated or truncated:
                break
        return out

    def case() -> str:
        env = gym.make(env_id, action_mode=mode)
        env.reset(seed=3)
        rng = np.random.default_rng(1)
        for _ in range(60):
            env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
        a, b = future(env, 9), future(twin, 9)
        env.close()
        twin.close()
        same = len(a) == len(b) and all(
            np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(a, b, strict=True))
        return "ran fine" if same else "diverged"
    return case


def copy_cases() -> list[tuple[str, Callable[[], str]]]:
    return [(f"{env_id} {mode} {how}", _copy_case(env_id, mode, how))
            for env_id in sorted(bipedenv.ENV_IDS) for mode in ("torque", "residual")
            for how in ("deepcopy", "pickle")]


# --- CLI arguments ------------------------------------------------------------------------
CLI_BAD: tuple[tuple[str, ...], ...] = (
    ("eval", "--env-kwargs", '{"foo": 1}'), ("eval", "--env-kwargs", '{"terrain_kwargs": 3}'),
    ("eval", "--env-kwargs", "[1]"), ("eval", "--env-kwargs", "{not json"),
    ("eval", "--env-kwargs", '{"terrain": "lava"}'),
    ("eval", "--env-kwargs", '{"friction": "abc"}'),
    ("eval", "--env-kwargs", '{"render_mode": 1}'),
    ("eval", "--env-kwargs", '{"pushes": [{"time": 1}]}'),
    ("eval", "--env-kwargs", '{"terrain": "rough", "terrain_kwargs": {"length": 1e9}}'),
    ("eval", "--episodes", "0"), ("eval", "--episodes", "2.5"), ("eval", "--seed", "-1"),
    ("eval", "--max-steps", "0"), ("eval", "--policy", "nonsense"),
    ("eval", "--policy", "missing.zip"), ("eval", "--policy", "pretrained:nosuch"),
    ("eval", "--env-id", "Walker2d-v5"), ("eval", "--out", "a_file/x.json"),
    ("eval", "--episodes=--"),
    ("video", "--fps", "-5"), ("video", "--fps", "0"), ("video", "--width", "0"),
    ("video", "--height", "100000"), ("video", "--seconds", "-1"),
    ("video", "--seconds", "inf"), ("video", "--max-steps", "0"),
    ("video", "--out", "x.gif"), ("video", "--out", "a_file/v.mp4"),
    ("video", "--env-kwargs", '{"width": 3}'),
    ("bench", "--pushes", "nan"), ("bench", "--pushes", "-10"), ("bench", "--workers", "0"),
    ("bench", "--seeds", "0"), ("bench", "--max-steps", "-3"), ("bench", "--robots", "x"),
    ("bench", "--terrains", "lava"), ("bench", "--no-reference"),
    ("bench", "--policy", "missing.zip"), ("bench", "--out", "a_file/b"),
    ("bench-speed", "--seconds", "inf"), ("bench-speed", "--seconds", "0"),
    ("bench-speed", "--rounds", "0"), ("bench-speed", "--robot", "x"),
    ("train", "--hyperparams", "missing.yml"), ("train", "--hyperparams", "bad.yml"),
    ("train", "--timesteps", "0"), ("train", "--n-envs", "100000"), ("train", "--seed", "-3"),
    ("train", "--eval-freq", "-1"), ("train", "--eval-episodes", "0"),
    ("train", "--checkpoint-freq", "0"), ("train", "--torch-threads", "999"),
    ("train", "--algo", "dqn"), ("train", "--set", "noequals"), ("train", "--set", "a=["),
    ("train", "--set", "env_kwargs.foo=1"), ("train", "--set", "env_kwargs=3"),
    ("train", "--set", "max_episode_steps=0"), ("train", "--resume", "no_such_run"),
    ("train", "--out", "a_file/run"),
    ("sweep", "--seeds", "-1"), ("sweep", "--workers", "0"), ("sweep", "--arms", "x"),
    ("sweep", "--out", "a_file/s"),
    ("curves", "--runs", "nolabel"), ("curves", "--runs", "a=missing_run"),
    ("curves", "--runs", "a=x", "--reference", "2"),
    ("curves", "--runs", "a=x", "--out", "c.xyz"),
    ("demo", "--seconds", "-1"), ("demo", "--seed", "-1"), ("demo", "--out", "a_file/d"),
    ("nosuch",),
)


class _WorkStarted(Exception):
    pass


@contextlib.contextmanager
def _no_work() -> Iterator[None]:
    """The CLI's work functions raise: a bad input must be refused before them."""
    from bipedenv import cli

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise _WorkStarted

    saved = [(owner, name, getattr(owner, name)) for owner, name in cli.work_entry_points()]
    for owner, name, _ in saved:
        setattr(owner, name, refuse)
    try:
        yield
    finally:
        for owner, name, value in saved:
            setattr(owner, name, value)


def _cli_case(argv: tuple[str, ...]) -> Callable[[], str]:
    def case() -> str:
        from bipedenv.cli import main

        err = io.StringIO()
        with (_no_work(), contextlib.redirect_stderr(err),
              contextlib.redirect_stdout(io.StringIO())):
            try:
                main(list(argv))
            except _WorkStarted:
                return "ran fine"  # accepted: the work would have started
            except SystemExit as stop:
                lines = err.getvalue().splitlines()
                if stop.code == 2 and len(lines) == 1:
                    return "clear error"
                return f"crash: exit {stop.code}, {len(lines)} lines on stderr"
        return "ran fine"
    return case


def cli_cases() -> list[tuple[str, Callable[[], str]]]:
    return [("bipedenv " + " ".join(argv), _cli_case(argv)) for argv in CLI_BAD]


# --- table --------------------------------------------------------------------------------
def measure() -> dict[str, list[tuple[str, str]]]:
    """Every case's (label, outcome), by kind."""
    groups = {"env kwargs": env_kwargs_cases, "actions": action_cases,
              "physics faults": physics_cases, "copies/pickles": copy_cases,
              "CLI arguments": cli_cases}
    results: dict[str, list[tuple[str, str]]] = {}
    with tempfile.TemporaryDirectory(prefix="bipedenv-reliability-") as tmp, \
            contextlib.chdir(tmp):
        Path("a_file").write_text("")  # a path under a plain file cannot be created
        Path("bad.yml").write_text("a: [\n")
        for kind in KINDS:
            results[kind] = [(label, run_case(fn)) for label, fn in groups[kind]()]
    return results


def _bucket(outcome: str) -> str:
    return "crash" if outcome.startswith("crash") else outcome


def table(results: dict[str, list[tuple[str, str]]], seconds: float) -> str:
    lines = [
        "# Reliability",
        "",
        "Regenerated by `python benchmarks/reliability.py --write` (the case list and the "
        "outcome rules are in its docstring); a fixed, seeded list of "
        f"{sum(len(v) for v in results.values())} cases, {seconds:.0f} s on the machine that "
        "wrote it. Each row counts the cases of one kind by outcome.",
        "",
        "| kind | cases | " + " | ".join(OUTCOMES) + " |",
        "|---|---:|" + "---:|" * len(OUTCOMES),
    ]
    total: Counter[str] = Counter()
    for kind in KINDS:
        counts = Counter(_bucket(o) for _, o in results[kind])
        total.update(counts)
        lines.append(f"| {kind} | {len(results[kind])} | "
                     + " | ".join(str(counts.get(o, 0)) for o in OUTCOMES) + " |")
    lines.append(f"| **all** | {sum(total.values())} | "
                 + " | ".join(str(total.get(o, 0)) for o in OUTCOMES) + " |")
    notable = [(kind, label, outcome) for kind in KINDS for label, outcome in results[kind]
               if _bucket(outcome) in ("crash", "unclear error", "diverged")]
    lines += ["", "## Cases that did not end in a clear error, sim_unstable or a clean run", ""]
    if not notable:
        lines.append("None.")
    for kind, label, outcome in notable:
        lines.append(f"- {kind}: `{label}` → {outcome}")
    accepted = [(kind, label) for kind in ("env kwargs", "CLI arguments")
                for label, outcome in results[kind] if outcome == "ran fine"]
    lines += ["", "## Bad-looking inputs that were accepted (ran fine)", "",
              "Values inside the documented domain (None for optional arguments, a bool for a "
              "flag, a large but bounded number) run; listed so a reader can judge them.", ""]
    lines += [f"- {kind}: `{label}`" for kind, label in accepted] or ["None."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true", help=f"also write {DOC}")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    results = measure()
    text = table(results, time.perf_counter() - start)
    print(text, end="")
    if args.write:
        DOC.write_text(text)
        print(f"wrote {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
