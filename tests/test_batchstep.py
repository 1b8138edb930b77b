"""The batched env's compiled whole step (bipedenv.batchstep) against the single env's step.

tests/test_vector.py holds observations, rewards, flags and info["fall"] of the default
configurations; here every info value (type included) of every step, over the settings the
compiled step has its own code for: command mode, the reference in the torque loop, speed
tracking, action-rate and fall terms, the x position and terrain scan rows, pushes, a changed
residual scale, a blow-up, SAME_STEP resets and the SB3 adapter; and the numerical pieces
(numpy's summation order, np.interp, the terrain lookup) on their own.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bipedenv  # noqa: F401  (registers the ids)
from bipedenv import batchstep
from bipedenv.vector import BipedVectorEnv, SB3VecEnv

pytestmark = pytest.mark.skipif(not batchstep.AVAILABLE, reason="compiled step unavailable")

LIMIT = 120


def _actions(env: Any, n_envs: int, steps: int, scale: float, seed: int = 3) -> np.ndarray:
    shape = (steps, n_envs, env.single_action_space.shape[0])
    return np.random.default_rng(seed).uniform(-scale, scale, shape).astype(np.float32)


def assert_same_value(batched: Any, single: Any, what: str) -> None:
    """Equal, and of the single env's type (an array: dtype and shape too)."""
    if isinstance(single, np.ndarray):
        assert isinstance(batched, np.ndarray), what
        assert batched.dtype == single.dtype and batched.shape == single.shape, what
        np.testing.assert_array_equal(batched, single, err_msg=what)
    else:
        assert type(batched) is type(single) or (
            isinstance(single, float | int | bool | np.number)
            and np.asarray(batched).dtype == np.asarray(single).dtype), (what, batched, single)
        assert batched == single, (what, batched, single)


def assert_same_info(batched: dict[str, Any], i: int, single: dict[str, Any], what: str) -> None:
    """Env i's entries of Gymnasium's batched info are the single env's info (besides a
    SAME_STEP reset's final observation and info)."""
    keys = {k for k in batched if not k.startswith("_") and batched["_" + k][i]
            and k not in ("final_obs", "final_info")}
    assert keys == set(single), (what, keys ^ set(single))
    for key, value in single.items():
        assert_same_value(batched[key][i], value, f"{what} {key}")


def _compare(kwargs: dict[str, Any], steps: int = 300, scale: float = 0.6,
             n_envs: int = 2, threads: int = 2) -> tuple[int, set[str]]:
    """The batched env (NEXT_STEP) and the single envs side by side, every value of every
    step; returns the number of episode ends and the fall causes seen."""
    venv = BipedVectorEnv(num_envs=n_envs, num_threads=threads, max_episode_steps=LIMIT,
                          **kwargs)
    assert all(st is not None for st in venv._steppers)
    # torque mode on fixed terrain without randomisation resets through the compiled reset
    compiled_reset = (kwargs.get("action_mode") == "torque"
                      and not kwargs.get("reference_in_loop")
                      and kwargs.get("terrain", "flat") in ("flat", "thesis", "steps", "slope")
                      and not any(k.endswith("_range") for k in kwargs))
    assert all(st.resets == compiled_reset for st in venv._steppers)
    singles = [gym.make("BTSLIPWalker-v0", max_episode_steps=LIMIT, **kwargs)
               for _ in range(n_envs)]
    obs, info = venv.reset(seed=20)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=20 + i)
        np.testing.assert_array_equal(obs[i], o)
        assert_same_info(info, i, inf, "reset")
    done = [False] * n_envs
    ends = 0
    falls: set[str] = set()
    for t, act in enumerate(_actions(venv, n_envs, steps, scale)):
        obs, reward, terminated, truncated, info = venv.step(act)
        for i, env in enumerate(singles):
            what = f"step {t} env {i}"
            if done[i]:
                o, inf = env.reset()
                assert reward[i] == 0.0 and not terminated[i] and not truncated[i]
                done[i] = False
            else:
                o, r, te, tr, inf = env.step(act[i])
                assert (reward[i], terminated[i], truncated[i]) == (r, te, tr), what
                done[i] = te or tr
                ends += done[i]
                falls.add(inf["fall"])
            np.testing.assert_array_equal(obs[i], o, err_msg=what)
            assert obs[i].dtype == o.dtype
            assert_same_info(info, i, inf, what)
    venv.close()
    for env in singles:
        env.close()
    return ends, falls


CASES = {
    "7link-command": {"action_mode": "command"},
    "5link-command-rough": {"robot": "five_link", "action_mode": "command", "terrain": "rough",
                            "terrain_kwargs": {"amplitude": 0.01}},
    "7link-torque-reference-pushes": {"action_mode": "torque", "reference_in_loop": True,
                                      "push_rate": 2.0, "push_start": 0.1},
    "5link-torque-pushes-speed": {"robot": "five_link", "action_mode": "torque",
                                  "push_rate": 2.0, "push_start": 0.1, "target_speed": 0.8},
    "7link-residual-terms": {"target_speed": 1.0, "action_rate_cost_weight": 0.3,
                             "fall_penalty": 5.0, "exclude_x_position": False,
                             "terrain": "rough", "terrain_scan_points": 8},
    "5link-residual-scan-pushes": {"robot": "five_link", "terrain": "thesis",
                                   "terrain_scan_points": 5, "terrain_scan_spacing": 0.37,
                                   "pushes": [{"time": 0.3, "force": (80.0, 10.0),
                                               "duration": 0.1, "body": "trunk"}],
                                   "fall_penalty": 1.0, "reset_noise_scale": 0.02},
    # torque mode: compiled autoresets (BatchStepper.reset), fixed terrain, noise or none
    "7link-torque-thesis-scan": {"action_mode": "torque", "terrain": "thesis",
                                 "terrain_scan_points": 6, "exclude_x_position": False,
                                 "reset_noise_scale": 0.0},
    "5link-torque-steps-noise": {"robot": "five_link", "action_mode": "torque",
                                 "terrain": "steps", "reset_noise_scale": 0.02},
    "7link-randomized-steps-frame-skip": {"friction_range": (0.5, 1.5),
                                          "mass_scale_range": (0.8, 1.2),
                                          "motor_strength_range": (0.8, 1.2),
                                          "terrain": "steps", "frame_skip": 4},
}

# a fall cause each of these runs meets (each code path of the fall check)
FALLS = {"7link-command": "trunk_pitch", "7link-torque-reference-pushes": "trunk_height",
         "5link-torque-pushes-speed": "contact:left_shin"}


@pytest.mark.parametrize("case", list(CASES))
def test_every_info_value_is_the_single_envs(case: str) -> None:
    scale = 0.3 if CASES[case].get("action_mode") == "torque" else 0.8
    ends, falls = _compare(CASES[case], scale=scale)
    assert ends >= 2  # falls or time limits, then resets
    assert FALLS.get(case, "") in falls


def test_every_info_value_in_the_default_case_on_one_thread() -> None:
    ends, _ = _compare({}, steps=250, n_envs=3, threads=1, scale=1.0)
    assert ends >= 3


def test_a_changed_residual_scale_and_a_blow_up() -> None:
    """set_residual_scale through call() takes effect at the next step; a NaN velocity blows
    the physics up (MuJoCo's warning, sim_unstable, the fall code) as in the single env."""
    kwargs = {"terrain": "rough"}
    venv = BipedVectorEnv(num_envs=2, num_threads=2, **kwargs)
    singles = [gym.make("BTSLIPWalker-v0", **kwargs) for _ in range(2)]
    venv.reset(seed=5)
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    acts = _actions(venv, 2, 12, 0.8)
    for t, act in enumerate(acts):
        if t == 4:
            venv.call("set_residual_scale", 0.5)
            for env in singles:
                env.unwrapped.set_residual_scale(0.5)
        if t == 8:
            venv.envs[1].data.qvel[0] = np.nan
            singles[1].unwrapped.data.qvel[0] = np.nan
        obs, reward, terminated, truncated, info = venv.step(act)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(act[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr)
            assert_same_info(info, i, inf, f"step {t} env {i}")
        if t == 8:
            assert info["sim_unstable"][1] and info["fall"][1] == "sim_unstable"
            assert terminated[1] and not terminated[0]
            break
    venv.close()


def test_same_step_autoreset_final_observation_and_info() -> None:
    kwargs = {"robot": "five_link", "action_mode": "command"}
    venv = BipedVectorEnv(num_envs=2, num_threads=2, autoreset_mode="same_step",
                          max_episode_steps=40, **kwargs)
    singles = [gym.make("BTSLIPWalker-v0", max_episode_steps=40, **kwargs) for _ in range(2)]
    venv.reset(seed=8)
    for i, env in enumerate(singles):
        env.reset(seed=8 + i)
    finals = 0
    for t, act in enumerate(_actions(venv, 2, 100, 1.0)):
        obs, reward, terminated, truncated, info = venv.step(act)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(act[i])
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr)
            if te or tr:
                finals += 1
                assert info["_final_obs"][i]
                np.testing.assert_array_equal(info["final_obs"][i], o)
                final = info["final_info"]
                for key, value in inf.items():
                    assert_same_value(final[key][i], value, f"final {t} {i} {key}")
                o, inf = env.reset()
            np.testing.assert_array_equal(obs[i], o)
            assert_same_info(info, i, inf, f"step {t} env {i}")
    assert finals >= 4
    venv.close()


def test_sb3_adapter_infos_are_the_single_envs() -> None:
    """Every per-env info value of SB3VecEnv is DummyVecEnv's over the single envs."""
    from stable_baselines3.common.env_util import make_vec_env

    kwargs = {"action_mode": "command", "terrain": "rough", "fall_penalty": 2.0}
    ours = SB3VecEnv(BipedVectorEnv(num_envs=2, num_threads=2, max_episode_steps=30,
                                    **kwargs))
    dummy = make_vec_env("BTSLIPWalker-v0", n_envs=2,
                         env_kwargs={**kwargs, "max_episode_steps": 30})
    for venv in (ours, dummy):
        venv.seed(4)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    ends = 0
    for act in np.random.default_rng(2).uniform(-1, 1, (70, 2, 5)).astype(np.float32):
        a, b = ours.step(act), dummy.step(act)
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        for ia, ib in zip(a[3], b[3], strict=True):
            assert set(ia) == set(ib) - {"episode"}  # DummyVecEnv's Monitor adds "episode"
            ends += "terminal_observation" in ib
            for key, value in ib.items():
                if key != "episode":
                    assert_same_value(ia[key], value, key)
    assert ends >= 2
    ours.close()
    dummy.close()


def test_envs_the_compiled_step_cannot_take_step_themselves() -> None:
    """The OSC mapping's Python controller loop: that env steps through its own step, with
    the same results; compiled_step=False steps every env so."""
    venv = BipedVectorEnv(num_envs=2, mapping="osc")
    assert venv._steppers == [None, None] and not venv.compiled_step
    venv.close()
    kwargs = {"terrain": "rough", "push_rate": 2.0, "push_start": 0.1}
    runs = []
    for compiled in (True, False):
        venv = BipedVectorEnv(num_envs=2, num_threads=2, max_episode_steps=50,
                              compiled_step=compiled, **kwargs)
        assert venv.compiled_step is compiled
        obs, _ = venv.reset(seed=1)
        rows = [obs]
        for act in _actions(venv, 2, 120, 0.8):
            obs, reward, terminated, truncated, info = venv.step(act)
            rows.append((obs, reward, terminated, truncated, info))
        runs.append(rows)
        venv.close()
    for a, b in zip(*runs, strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
            continue
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert set(a[4]) == set(b[4])
        for key, value in b[4].items():
            if value.dtype == object:
                assert list(a[4][key]) == list(value)
            else:
                assert a[4][key].dtype == value.dtype
                np.testing.assert_array_equal(a[4][key], value)


def test_supports_leaves_out_what_the_kernel_cannot_reproduce() -> None:
    from bipedenv.envs.btslip_walker import BTSLIPWalkerEnv

    class Shaped(BTSLIPWalkerEnv):
        def step(self, action: Any) -> Any:
            obs, reward, terminated, truncated, info = super().step(action)
            return obs, 2.0 * reward, terminated, truncated, info

    env = BTSLIPWalkerEnv()
    assert batchstep.supports(env)
    env.render_mode = "human"  # renders inside step (headless here: set, not opened)
    assert not batchstep.supports(env)
    assert not batchstep.supports(Shaped())
    assert not batchstep.supports(BTSLIPWalkerEnv(mapping="osc"))
    with pytest.raises(ValueError, match="own step"):
        batchstep.BatchStepper(Shaped(), batchstep.Layout(2, 4, 6))


def test_a_changed_time_limit_applies_to_the_compiled_steps() -> None:
    venv = BipedVectorEnv(num_envs=2, max_episode_steps=50)
    venv.reset(seed=0)
    venv.max_episode_steps = 3
    for _ in range(3):
        _, _, terminated, truncated, _ = venv.step(np.zeros((2, 6)))
    assert truncated.all() and not terminated.any()
    with pytest.raises(ValueError, match="max_episode_steps"):
        venv.max_episode_steps = 0
    venv.close()


def test_the_envs_python_state_is_synced_before_anyone_reads_it() -> None:
    venv = BipedVectorEnv(num_envs=2, terrain="rough")
    single = gym.make("BTSLIPWalker-v0", terrain="rough").unwrapped
    venv.reset(seed=3)
    single.reset(seed=3)
    for act in _actions(venv, 2, 20, 0.5):
        venv.step(act)
        single.step(act[0])
    contacts, height = venv.get_attr("_contacts")[0], venv.get_attr("_trunk_height")[0]
    np.testing.assert_array_equal(contacts.foot_contacts, single._contacts.foot_contacts)
    assert contacts.non_foot_geom == single._contacts.non_foot_geom
    assert height == single._trunk_height
    np.testing.assert_array_equal(venv.call("_get_obs")[0], single._get_obs())
    venv.close()


def test_pairwise_sum_is_numpys_add_reduce() -> None:
    rng = np.random.default_rng(0)
    # up to 1 << 17 values: 10 levels of halving, past any frame_skip x nu an env can have
    sizes = [*range(1, 300), 480, 600, 1000, 1023, 1029, 2000, 4097, 6000, 50_001, 1 << 17]
    for n in sizes:
        a = np.square(rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n))
        assert batchstep.pairwise_sum(a, 0, n) == np.add.reduce(a, axis=None), n
        # an offset window sums as its own slice does
        assert batchstep.pairwise_sum(a, 3, n - 3) == np.add.reduce(a[3:], axis=None), n
    a = np.square(rng.normal(size=(10, 6)))
    assert batchstep.pairwise_sum(a.reshape(-1), 0, 60) == np.add.reduce(a, axis=None)
    assert batchstep.pairwise_sum(np.zeros(3), 1, 0) == 0.0


def test_interp_and_height_are_numpys_and_the_profiles() -> None:
    env = gym.make("BTSLIPWalker-v0", terrain="rough").unwrapped
    env.reset(seed=0)
    profile = env.biped.profile
    xs, surface = profile.xs, profile.surface
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.uniform(xs[0] - 1, xs[-1] + 1, 3000), xs[:50], xs[-3:],
                             [np.nan, np.inf, -np.inf, xs[0], xs[-1]]])
    expected = np.interp(points, xs, surface)
    grid = profile.grid
    for x, z in zip(points, expected, strict=True):
        got = batchstep.interp(float(x), xs, surface)
        assert got == z or (np.isnan(got) and np.isnan(z)), x
        h = batchstep._height_at(float(x), surface, grid.x_min, grid.spacing)
        ref = profile.height_at(float(x))
        assert h == ref or (np.isnan(h) and np.isnan(ref)), x
    env.close()


def test_an_idle_push_window_is_what_the_push_schedule_finds() -> None:
    """Where the stepper skips the push schedule (no push acts in the policy step, none is
    drawn), the schedule gives zero forces and leaves the generator and the rng as they were."""
    from bipedenv.envs.btslip_walker import BTSLIPWalkerEnv

    env = BTSLIPWalkerEnv(push_rate=3.0, push_start=0.1, push_duration=0.05,
                          pushes=[{"time": 0.5, "force": (60.0, 0.0), "duration": 0.013}])
    stepper = batchstep.BatchStepper(env, batchstep.Layout(2, 4, 6))
    env.reset(seed=9)
    seen = {True: 0, False: 0}
    for _ in range(150):
        t0 = float(env.data.time)
        idle = stepper._pushes_idle(t0)
        seen[idle] += 1
        state = env.np_random.bit_generator.state
        current = env._pushes._random
        forces = env._push_schedule(t0)[1]
        if idle:
            assert not forces.any() and not env._push_force.any()
            assert env.np_random.bit_generator.state == state
            assert env._pushes._random is current
        env.step(np.zeros(6))
    assert seen[True] > 20 and seen[False] > 5


def test_the_packed_call_passes_each_slot_where_the_step_takes_it() -> None:
    """_step_packed rebuilds the table's arrays in _SLOTS order, each with the view of its
    dtype and dimensions, into _step_env's parameters of the same names."""
    import inspect
    import re

    slots = batchstep._SLOTS
    scalars = {"m", "d", "ip", "fp", "row", "actions", "warn_addr", "warn_stride", "warnings0",
               "obs", "rewards", "terminated", "truncated", "rec", "elapsed", "done"}
    params = [p for p in inspect.signature(batchstep._step_env.py_func).parameters
              if p not in scalars]
    assert params == [name for name, _, _ in slots]
    source = inspect.getsource(batchstep._step_packed.py_func)
    calls = re.findall(r"_([fisn])(\d)\(tab, (\d+)", source)
    assert [int(k) for _, _, k in calls] == list(range(len(slots)))
    kinds = {"f": "f8", "i": "i8", "s": "f4", "n": "i4"}
    for (kind, ndim, _), (name, dtype, slot_ndim) in zip(calls, slots, strict=True):
        assert (kinds[kind], int(ndim)) == (dtype, slot_ndim), name


def _add_info_env_by_env(venv: BipedVectorEnv) -> dict[str, Any]:
    """Gymnasium's own batched info of the last step: ``_add_info`` env by env."""
    infos: dict[str, Any] = {}
    for i, info in enumerate(venv._info_list()):
        infos = venv._add_info(infos, info, i)
    return infos


@pytest.mark.parametrize("kwargs", [{"robot": "five_link", "action_mode": "torque"},
                                    {"action_mode": "torque", "reference_in_loop": True}])
def test_steps_with_resets_give_add_infos_batched_info(kwargs: dict[str, Any]) -> None:
    """A step in which some envs reset (NEXT_STEP) and the rest step: the info, built from the
    record rows with the resetting envs' rows patched in, is the one ``_add_info`` builds env
    by env — the same keys in the same order, masks, dtypes and every value."""
    venv = BipedVectorEnv(num_envs=4, num_threads=2, max_episode_steps=LIMIT, **kwargs)
    venv.reset(seed=3)
    mixed = 0
    for act in _actions(venv, 4, 150, 0.8):
        resetting = venv._done.copy()
        _, _, _, _, info = venv.step(act)
        if not resetting.any() or resetting.all():
            continue
        mixed += 1
        expected = _add_info_env_by_env(venv)
        assert list(info) == list(expected)
        for key, value in expected.items():
            assert info[key].dtype == value.dtype, key
            assert info[key].shape == value.shape, key
            for i in range(venv.num_envs):
                assert_same_value(info[key][i], value[i], f"{key}[{i}]")
    assert mixed >= 3
    venv.close()


# The sparse constraint Jacobian's index arrays: arena memory MuJoCo leaves unwritten when
# the Jacobian is dense (whatever an earlier step left there).
_SPARSE_INDEX = ("rownnz", "rowadr", "rowsuper", "colind")


def _data_arrays(data: Any, dense: bool = True) -> dict[str, np.ndarray]:
    """Every array of an MjData (state, derived quantities, contacts, warnings)."""
    out = {}
    for name in dir(data):
        if name.startswith("_") or (dense and name.endswith(_SPARSE_INDEX)):
            continue
        try:
            value = getattr(data, name)
        except Exception:  # noqa: BLE001 (bindings that need arguments)
            continue
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    return out


@pytest.mark.parametrize("kwargs", [
    {"action_mode": "torque"},
    {"robot": "five_link", "action_mode": "torque", "terrain": "thesis",
     "terrain_scan_points": 4, "push_rate": 2.0, "push_start": 0.1},
    {"action_mode": "torque", "terrain": "slope", "reset_noise_scale": 0.0},
])
def test_the_compiled_reset_is_env_reset(kwargs: dict[str, Any]) -> None:
    """BatchStepper.reset against env.reset() on a twin: every MjData array, the observation,
    the info (values and types), the generator's state after, and the env's Python state
    (after the sync), over 30 resets, each after a few random-torque steps."""
    venv = BipedVectorEnv(num_envs=1, num_threads=1, **kwargs)
    twin = gym.make("BTSLIPWalker-v0", **kwargs).unwrapped
    venv.reset(seed=5)
    twin.reset(seed=5)
    stepper, env = venv._steppers[0], venv.envs[0]
    assert stepper is not None and stepper.resets
    rng = np.random.default_rng(1)
    for k in range(30):
        for _ in range(k % 4):  # the same steps on both: the reset starts from a used MjData
            act = rng.uniform(-0.3, 0.3, env.action_space.shape)
            env.step(act)
            twin.step(act)
        stepper.reset(0, venv._obs, venv._rec)
        info = stepper.reset_info(venv._rec[0])
        obs, single = twin.reset()
        np.testing.assert_array_equal(venv._obs[0], obs)
        assert list(info) == list(single)
        for key, value in single.items():
            assert_same_value(info[key], value, f"reset {k} {key}")
        assert env.np_random.bit_generator.state == twin.np_random.bit_generator.state
        dense = not mujoco.mj_isSparse(env.model)
        ours, theirs = _data_arrays(env.data, dense), _data_arrays(twin.data, dense)
        assert ours.keys() == theirs.keys()
        for name, value in theirs.items():
            np.testing.assert_array_equal(ours[name], value, err_msg=f"reset {k} data.{name}")
        stepper.sync()
        np.testing.assert_array_equal(env._contacts.foot_contacts, twin._contacts.foot_contacts)
        assert env._contacts.non_foot_geom == twin._contacts.non_foot_geom
        assert env._trunk_height == twin._trunk_height
        assert env._warnings0 == twin._warnings0
        np.testing.assert_array_equal(env._push_force, twin._push_force)
        np.testing.assert_array_equal(env._last_action, twin._last_action)
        assert env._pushes._random == twin._pushes._random
    venv.close()
    twin.close()


@pytest.mark.parametrize("kwargs", [
    {"action_mode": "residual"},  # the reference resets in the loop
    {"action_mode": "torque", "reference_in_loop": True},
    {"action_mode": "torque", "terrain": "rough"},  # redrawn at each reset
    {"action_mode": "torque", "mass_scale_range": (0.9, 1.1)},
    {"action_mode": "torque", "initial_state": "standing"},
])
def test_the_compiled_reset_leaves_out_what_it_cannot_reproduce(kwargs: dict[str, Any]) -> None:
    venv = BipedVectorEnv(num_envs=1, num_threads=1, **kwargs)
    assert venv._steppers[0] is not None and not venv._steppers[0].resets
    venv.close()


def test_a_step_in_which_every_env_resets_has_no_reward_terms() -> None:
    """All envs end together (the time limit), so the next step only resets (compiled resets):
    its info is the reset infos' keys alone, as ``_add_info`` builds it."""
    venv = BipedVectorEnv(num_envs=3, num_threads=2, max_episode_steps=3, action_mode="torque")
    venv.reset(seed=1)
    for _ in range(3):
        venv.step(np.zeros((3, 6)))
    assert venv._done.all() and all(st.resets for st in venv._steppers)
    _, reward, _, _, info = venv.step(np.zeros((3, 6)))
    assert venv._reset_rows.all() and not reward.any()
    expected = _add_info_env_by_env(venv)
    assert list(info) == list(expected) and "reward_alive" not in info
    for key, value in expected.items():
        assert info[key].dtype == value.dtype, key
        for i in range(3):
            assert_same_value(info[key][i], value[i], f"{key}[{i}]")
    _, _, _, _, info = venv.step(np.zeros((3, 6)))  # a step again: the terms are back
    assert info["_reward_alive"].all()
    venv.close()
