"""Property-based fuzzing of the envs (issue 12): every registered id, keyword arguments drawn
from valid and invalid values of every kind (numbers in and out of range, NaN/inf, text,
bools, complex, containers, None, unknown names), then a few steps with drawn actions.

Properties: construction either works or raises ``ValueError``/``TypeError`` whose message
names one of the arguments given; a built env resets and steps without raising for any finite
action, with a finite reward and a finite observation in its space; a bad action raises
``ValueError`` naming the action; nothing hangs or allocates without bound. The default run is
derandomised with a small budget; ``BIPEDENV_FUZZ_EXAMPLES=500`` searches more, with fresh
random inputs.
"""

from __future__ import annotations

import copy
import inspect
import math
import os
import resource
import time
from typing import Any

import numpy as np
from bipedenv.controllers.five_link import FiveLinkParams
from bipedenv.controllers.seven_link import SevenLinkParams
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import bipedenv
from bipedenv.envs import BipedEnv, BTSLIPWalkerEnv, Push
from bipedenv.terrain import Flat, Steps

# BIPEDENV_FUZZ_EXAMPLES=N searches N fresh random examples instead of the fixed default set.
_EXAMPLES = os.environ.get("BIPEDENV_FUZZ_EXAMPLES")
FUZZ_SETTINGS = settings(
    max_examples=int(_EXAMPLES) if _EXAMPLES else 100, derandomize=not _EXAMPLES, deadline=None,
    database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
STEPS = 3
MAX_SECONDS_PER_EXAMPLE = 30.0  # a hang guard: the slowest valid example takes ~1 s
MAX_RSS_GROWTH_KB = 1_500_000

JUNK = st.sampled_from([None, "1", "0.5", "False", True, False, 1 + 2j, [1.0], (1.0, 2.0, 3.0),
                        {}, b"x", np.float32(0.5), np.int64(2), np.bool_(True),
                        np.array([1.0, 2.0]), object()])
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


def num(lo: float, hi: float) -> st.SearchStrategy[Any]:
    """Mostly in [lo, hi] (the valid range and a little around it), sometimes anything."""
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), st.integers(int(lo), int(hi)),
                     ANY_FLOAT, JUNK)


def whole(lo: int, hi: int) -> st.SearchStrategy[Any]:
    return st.one_of(st.integers(lo, hi), st.integers(lo, hi), st.floats(lo, hi), JUNK)


def pair_of(lo: float, hi: float) -> st.SearchStrategy[Any]:
    bounds = st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(lambda p: tuple(sorted(p)))
    return st.one_of(st.none(), bounds, bounds, st.tuples(num(lo, hi), num(lo, hi)),
                     st.lists(st.floats(lo, hi), max_size=3), JUNK)


TERRAIN_PARAMS = {
    "amplitude": num(0, 1.2), "offset": num(0, 1.2), "frequency": num(0, 1200),
    "start": num(-10, 10), "length": num(0, 60), "correlation_length": num(0, 1),
    "seed": whole(-2, 10**6), "ramp": num(0, 5), "height": num(0, 1.2), "n_steps": whole(-1, 50),
    "descending": st.one_of(st.booleans(), JUNK), "degrees": num(-50, 50), "foo": JUNK,
}
PUSH = st.one_of(
    st.fixed_dictionaries({}, optional={"time": num(-1, 3), "force": pair_of(-2e4, 2e4),
                                        "duration": num(0, 1), "body": st.sampled_from(
                                            ["trunk", "left_shin", "head", 1]),
                                        "when": st.just(1.0)}),
    st.builds(Push, time=st.floats(0, 2), force=st.tuples(st.floats(-300, 300),
                                                          st.floats(-300, 300))),
    JUNK,
)
KWARGS: dict[str, st.SearchStrategy[Any]] = {
    "robot": st.sampled_from(["seven_link", "five_link", "six_link", 3, None, ["seven_link"]]),
    "action_mode": st.sampled_from(["torque", "residual", "position", 1]),
    "terrain": st.sampled_from(["flat", "thesis", "rough", "steps", "slope", "ice", 3, None,
                                Flat(), Steps(height=0.02)]),
    "terrain_kwargs": st.one_of(st.none(), st.dictionaries(
        st.sampled_from(sorted(TERRAIN_PARAMS)), st.none(), max_size=3).flatmap(
            lambda d: st.fixed_dictionaries({k: TERRAIN_PARAMS[k] for k in d})), JUNK),
    "frame_skip": whole(-2, 1100),
    "render_mode": st.sampled_from([None, None, "rgb_array", "depth_array", "human", "ascii", 1]),
    "width": whole(-5, 10000),
    "height": whole(-5, 10000),
    "camera_name": st.sampled_from(["track", "side", 0, None]),
    "forward_reward_weight": num(-2e6, 2e6),
    "target_speed": st.one_of(st.none(), num(-20, 20)),
    "speed_tolerance": num(0, 200),
    "healthy_reward": num(-2e6, 2e6),
    "ctrl_cost_weight": num(-1, 2e6),
    "residual_cost_weight": num(-1, 2e6),
    "residual_scale": num(0, 3),
    "healthy_height_range": pair_of(-1, 3),
    "healthy_pitch_range": pair_of(-4, 4),
    "initial_state": st.sampled_from(["gait", "standing", "lying", None]),
    "reset_noise_scale": num(0, 2),
    "friction": num(0, 20),
    "friction_range": pair_of(0, 20),
    "mass_scale_range": pair_of(0, 200),
    "motor_strength_range": pair_of(0, 200),
    "pushes": st.one_of(st.lists(PUSH, max_size=3), JUNK),
    "push_rate": num(0, 200),
    "push_magnitude_range": pair_of(0, 2e4),
    "push_duration": num(0, 2),
    "push_body": st.sampled_from(["trunk", "left_shin", "head", 1]),
    "push_start": num(-1, 5),
    "terrain_scan_points": whole(-2, 1100),
    "terrain_scan_spacing": num(0, 20),
    "exclude_x_position": st.one_of(st.booleans(), JUNK),
    "reference_params": st.sampled_from([None, None, "x", 1, FiveLinkParams(),
                                         SevenLinkParams()]),
    "mapping": st.sampled_from(["jt", "jt", "osc", "pd", 1]),
    "reference_in_loop": st.sampled_from([None, True, False, 1, "yes", np.bool_(True)]),
    "terrain_x_max": num(0, 2500),
    "not_an_argument": JUNK,
}
# Every constructor argument is fuzzed, also ones added after this file: a generic strategy for
# those (numbers around 0, flags, text, junk).
GENERIC = st.one_of(num(-10, 10), st.booleans(), st.sampled_from(["", "x", "sagittal"]), JUNK)
KWARGS.update({name: GENERIC for name in inspect.signature(BipedEnv.__init__).parameters
               if name not in KWARGS and name != "self"})


def _named(message: str, kwargs: dict[str, Any]) -> bool:
    """Whether the error names one of the arguments (or the terrain / push field in them)."""
    names = set(kwargs)
    if isinstance(kwargs.get("terrain_kwargs"), dict):
        names |= {str(k) for k in kwargs["terrain_kwargs"]}
    if "pushes" in kwargs or "push_body" in kwargs:
        names.add("push")
    return any(n in message for n in names)


def _actions(nu: int) -> st.SearchStrategy[tuple[bool, Any]]:
    """(valid, action): finite arrays of any size are valid (clipped); the rest are not."""
    finite = st.floats(-1e300, 1e300)
    valid = st.one_of(
        st.lists(st.floats(-1.5, 1.5), min_size=nu, max_size=nu).map(np.array),
        st.lists(finite, min_size=nu, max_size=nu).map(np.array),
        st.lists(st.floats(-1, 1, width=32), min_size=nu, max_size=nu).map(
            lambda v: np.array(v, dtype=np.float32)),
        st.lists(st.integers(-3, 3), min_size=nu, max_size=nu),
        st.just(np.zeros(nu)),
    ).map(lambda a: (True, a))
    invalid = st.one_of(
        st.lists(st.sampled_from([math.nan, math.inf, -math.inf, 0.0]), min_size=nu,
                 max_size=nu).filter(lambda v: not all(map(math.isfinite, v))).map(np.array),
        st.integers(0, 8).filter(lambda n: n != nu).map(np.zeros),
        st.just(np.zeros((1, nu))),
        st.just(np.zeros(nu, dtype=complex) + 1j),
        st.just(np.zeros(nu, dtype=bool)),
        st.just(["0"] * nu),
        st.just(None),
        st.just("left"),
    ).map(lambda a: (False, a))
    return st.one_of(valid, valid, invalid)


@FUZZ_SETTINGS
@given(env_id=st.sampled_from(sorted(bipedenv.ENV_IDS)),
       kwargs=st.lists(st.sampled_from(sorted(KWARGS)), max_size=5, unique=True).flatmap(
           lambda names: st.fixed_dictionaries({k: KWARGS[k] for k in names})),
       seed=st.integers(0, 2**32 - 1),
       data=st.data())
def _fuzz_env(env_id: str, kwargs: dict[str, Any], seed: int, data: st.DataObject) -> None:
    # The Python OSC controller costs ~20 ms a physics step on the 7-link: keep its examples
    # to short policy steps so the budget holds.
    fs = kwargs.get("frame_skip", 10)
    assume(not (kwargs.get("mapping") == "osc" and isinstance(fs, int | np.integer)
                and fs > 20))
    start = time.perf_counter()
    full = {**bipedenv.ENV_IDS[env_id], **kwargs}
    try:
        env = BTSLIPWalkerEnv(**full)
    except (ValueError, TypeError) as err:
        # It may name an id's preset argument that a given one conflicts with.
        assert _named(str(err), full), f"{type(err).__name__}: {err} (kwargs {kwargs})"
        return
    try:
        obs, info = env.reset(seed=seed)
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        nu = env.action_space.shape[0]
        for _ in range(STEPS):
            valid, action = data.draw(_actions(nu), label="action")
            if not valid:
                try:
                    env.step(action)
                except ValueError as err:
                    assert "action" in str(err), err
                else:
                    raise AssertionError(f"no error for the action {action!r}")
                continue
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs), obs
            assert math.isfinite(reward), (reward, info)
            assert isinstance(terminated, bool) and isinstance(truncated, bool)
            if terminated or truncated:
                env.reset()
        if data.draw(st.booleans(), label="copy"):  # a copy steps like the original
            clone = copy.deepcopy(env)
            for a in (np.zeros(nu), np.full(nu, 0.3)):
                ours, theirs = env.step(a), clone.step(a)
                assert np.array_equal(ours[0], theirs[0]) and ours[1:4] == theirs[1:4]
                assert ours[4]["fall"] == theirs[4]["fall"]
            clone.close()
    finally:
        env.close()
    assert time.perf_counter() - start < MAX_SECONDS_PER_EXAMPLE


def test_env_kwargs_and_actions_never_crash_hang_or_go_non_finite() -> None:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    _fuzz_env()
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert growth < MAX_RSS_GROWTH_KB, f"peak memory grew by {growth / 1024:.0f} MiB"
