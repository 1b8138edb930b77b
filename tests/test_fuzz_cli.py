"""Property-based: random option values for every subcommand either exit with code 2 and one
line on stderr, or (valid input) reach the command's work, which is replaced here by a stub
that stops the run. No input may end in a traceback or any other exception.

Budget: a few dozen examples per property, no deadline (the first env build JIT-compiles);
generated inputs fail the argument checks or do the checks' own small work (one env build).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bipedenv import cli
from bipedenv.cli import main

FUZZ = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


class WorkStarted(Exception):
    pass


@contextlib.contextmanager
def no_work() -> Iterator[None]:
    """The work functions raise WorkStarted: valid input stops where the work would begin."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise WorkStarted

    with pytest.MonkeyPatch.context() as mp:
        for owner, name in cli.work_entry_points():
            mp.setattr(owner, name, refuse)
        yield


def outcome(argv: list[str]) -> str:
    """'usage' (exit 2, one line on stderr) or 'work'; anything else fails the test."""
    err = io.StringIO()
    with no_work(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            main(argv)
        except WorkStarted:
            return "work"
        except SystemExit as stop:
            lines = err.getvalue().splitlines()
            assert stop.code == 2, (argv, stop.code, err.getvalue())
            assert len(lines) == 1, (argv, err.getvalue())
            assert lines[0].startswith("bipedenv"), lines[0]
            return "usage"
    raise AssertionError(f"{argv} returned without reaching the work")


def _is_int(text: str) -> bool:
    try:
        int(text, 10)
    except ValueError:
        return False
    return True


# Values no integer option accepts, and values no range check lets through.
not_an_int = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12).filter(lambda t: not _is_int(t)),
    st.sampled_from(["1e3", "0x10", "1_0.5", "", " ", "NaN", "--", "½"]),
)
not_a_finite_number = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "NaN", "Infinity", "", "1,5", "one", "1e999"]),
    st.text(max_size=12).filter(lambda t: not _finite(t)),
)


def _finite(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def outside(lo: int, hi: int | None = None) -> st.SearchStrategy[str]:
    below = st.integers(max_value=lo - 1)
    out = below if hi is None else st.one_of(below, st.integers(min_value=hi + 1))
    return st.one_of(out.map(str), not_an_int)


# (subcommand, option, invalid values): every bounded numeric option of every subcommand.
INT_OPTIONS = [
    ("eval", "--episodes", outside(1)), ("eval", "--seed", outside(0, 2**63 - 1)),
    ("eval", "--max-steps", outside(1)),
    ("video", "--fps", outside(1, 1000)), ("video", "--width", outside(16, 4096)),
    ("video", "--height", outside(16, 4096)), ("video", "--max-steps", outside(1, 360_000)),
    ("video", "--seed", outside(0, 2**63 - 1)),
    ("bench", "--workers", outside(1)), ("bench", "--seeds", outside(1)),
    ("bench", "--max-steps", outside(1)),
    ("bench-speed", "--rounds", outside(1, 1000)),
    ("train", "--timesteps", outside(1)), ("train", "--n-envs", outside(1, 256)),
    ("train", "--seed", outside(0, 2**32 - 1 - 256)), ("train", "--eval-freq", outside(0)),
    ("train", "--torch-threads", outside(0, 256)),
    ("sweep", "--workers", outside(1)), ("sweep", "--seeds", outside(0, 2**32 - 1 - 256)),
    ("sweep", "--timesteps", outside(1)), ("sweep", "--n-envs", outside(1, 256)),
    ("train", "--eval-episodes", outside(1)), ("train", "--eval-max-steps", outside(1)),
    ("train", "--checkpoint-freq", outside(1)),
    ("demo", "--seed", outside(0, 2**63 - 1)),
]
FLOAT_OPTIONS = [
    ("video", "--seconds", 0.01, 3600.0), ("demo", "--seconds", 0.01, 3600.0),
    ("bench-speed", "--seconds", 0.01, 3600.0), ("bench", "--pushes", 0.0, math.inf),
    ("curves", "--reference", 0.0, 1.0),
]
_CURVES = ["--runs", "a=nowhere"]  # curves needs --runs; the bad option is found first


@pytest.mark.parametrize(("command", "option", "values"), INT_OPTIONS,
                         ids=[f"{c} {o}" for c, o, _ in INT_OPTIONS])
def test_invalid_integers_are_usage_errors(command: str, option: str,
                                           values: st.SearchStrategy[str]) -> None:
    @FUZZ
    @given(value=values)
    def check(value: str) -> None:
        assert outcome([command, f"{option}={value}"]) == "usage"

    check()


@pytest.mark.parametrize(("command", "option", "lo", "hi"), FLOAT_OPTIONS,
                         ids=[f"{c} {o}" for c, o, _, _ in FLOAT_OPTIONS])
def test_invalid_numbers_are_usage_errors(command: str, option: str, lo: float,
                                          hi: float) -> None:
    out_of_range = st.floats(max_value=lo, exclude_max=True)
    if math.isfinite(hi):
        out_of_range = st.one_of(out_of_range, st.floats(min_value=hi, exclude_min=True))
    values = st.one_of(not_a_finite_number, out_of_range.map(repr))
    extra = _CURVES if command == "curves" else []

    @FUZZ
    @given(value=values)
    def check(value: str) -> None:
        assert outcome([command, f"{option}={value}", *extra]) == "usage"

    check()


json_scalar = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                        st.floats(allow_nan=False, allow_infinity=False),
                        st.text(max_size=6))
json_value = st.recursive(json_scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6)
ENV_KEYS = cli._env_parameters()
wrong_typed = st.one_of(st.text(max_size=6), st.lists(json_scalar, min_size=3, max_size=4),
                        st.dictionaries(st.text(max_size=4), json_scalar, min_size=1,
                                        max_size=2),
                        st.sampled_from([float("nan"), float("inf"), -1e300]))
env_kwargs = st.one_of(
    # not a JSON object, or no JSON at all
    json_value.filter(lambda v: not isinstance(v, dict)).map(json.dumps),
    st.text(max_size=10).filter(lambda t: not t.startswith("{")),
    # an unknown key
    st.dictionaries(st.text(min_size=1, max_size=8).filter(lambda k: k not in ENV_KEYS),
                    json_value, min_size=1, max_size=2).map(json.dumps),
    # a known key with a value of the wrong kind (the env's own checks answer)
    st.builds(lambda k, v: json.dumps({k: v}),
              st.sampled_from([k for k in ENV_KEYS if k != "reference_params"]), wrong_typed),
    # terrain kwargs that are not an object, or unknown to the terrain
    st.builds(lambda v: json.dumps({"terrain": "rough", "terrain_kwargs": v}),
              st.one_of(json_scalar, st.lists(json_scalar, max_size=2),
                        st.dictionaries(st.sampled_from(["height", "bumpiness", "seed"]),
                                        wrong_typed, min_size=1, max_size=1))),
)


@pytest.mark.parametrize("command", ["eval", "video"])
def test_random_env_kwargs_never_crash(command: str) -> None:
    seen: set[str] = set()

    @FUZZ
    @given(text=env_kwargs)
    def check(text: str) -> None:
        seen.add(outcome([command, "--env-kwargs", text, "--out",
                          "out/fuzz.mp4" if command == "video" else "out/fuzz.json"]))

    with contextlib.chdir(_tmp()):
        check()
    assert "usage" in seen  # the generator does produce bad input


def _tmp() -> str:
    import tempfile

    return tempfile.mkdtemp(prefix="bipedenv-fuzz-cli-")


overrides = st.one_of(
    st.text(max_size=10).filter(lambda t: "=" not in t),  # not KEY=VALUE
    st.builds(lambda v: f"env_kwargs.{v[0]}={v[1]}",
              st.tuples(st.text(min_size=1, max_size=6,
                                alphabet=st.characters(categories=["Ll"])).filter(
                                    lambda k: k not in ENV_KEYS),
                        st.sampled_from(["1", "x", "[1, 2]", "{a: 1}"]))),
    st.builds(lambda k, v: f"env_kwargs.{k}={v}",
              st.sampled_from(["friction", "residual_scale", "frame_skip", "robot", "terrain",
                               "ctrl_cost_weight", "exclude_x_position"]),
              st.sampled_from(["[", "]", "{", "abc", "[1, 2, 3]", "{a: b}", ".nan", "-.inf",
                               "'1'", "null: x: y"])),
    st.sampled_from(["env_kwargs=3", "env_kwargs=[1]", "max_episode_steps=0",
                     "max_episode_steps=abc", "max_episode_steps=1.5", "a=[", "=1",
                     "env_kwargs.terrain_kwargs=5"]),
)


def test_random_train_overrides_never_crash() -> None:
    @FUZZ
    @given(item=overrides)
    def check(item: str) -> None:
        outcome(["train", "--set", item, "--out", "out/fuzz_run"])

    with contextlib.chdir(_tmp()):
        check()


@FUZZ
@given(items=st.lists(st.text(max_size=8), min_size=1, max_size=3))
def test_random_curves_runs_never_crash(items: list[str]) -> None:
    with contextlib.chdir(_tmp()):
        # nothing here is a run folder: every item is malformed or has no evaluations.csv
        assert outcome(["curves", "--runs", *items, "--out", "c.png"]) == "usage"
