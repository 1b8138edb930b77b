"""A native batched vector env: N bipeds in one process, stepped by a team of threads.

``gymnasium.make_vec("BTSLIPWalker-v0", num_envs=N)`` (every registered id; the default
vectorization mode of these ids is ``"vector_entry_point"``) returns a :class:`BipedVectorEnv`.
Each sub-env is the single env (:class:`bipedenv.envs.BTSLIPWalkerEnv`) built with the same
kwargs; a policy step of a sub-env is one compiled call that releases the GIL for the whole step
(:mod:`bipedenv.batchstep`: physics, controller, contact scan, fall check, reward, observation
and the info's numbers, written into the batch's arrays), so ``num_threads`` threads (the
calling thread and ``num_threads - 1`` workers, :class:`bipedenv.team.Team`), each taking the
next env not yet stepped, overlap nearly all of it; the info is assembled from those arrays.
``compiled_step=False`` steps every sub-env through its own ``step`` instead (the physics loop
alone without the GIL, :mod:`bipedenv.steploop`): the same results, slower on several
threads. A sub-env the compiled step cannot reproduce (the Python controller loop of
``mapping="osc"``, ``render_mode="human"``) is stepped by its own ``step`` either way. The
compiled step leaves a sub-env's Python-side contact scan and trunk height behind its MjData:
``call``, ``get_attr`` and ``set_attr`` (and the SB3 adapter's) bring them up to date first,
so reach the sub-envs through those rather than ``envs[i]`` directly.

Semantics (Gymnasium 1.x):

- Autoreset: ``autoreset_mode`` [``AutoresetMode.NEXT_STEP``]: a sub-env that ended is reset by
  the *next* ``step`` (its action is ignored; reward 0, not terminated or truncated, the reset
  info); ``SAME_STEP``: reset at once, the final observation and info in ``info["final_obs"]``
  / ``info["final_info"]``; ``DISABLED``: the caller resets through ``reset(options=
  {"reset_mask": mask})``.
- Seeds: ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``, a list gives one seed per env;
  every sub-env keeps its own generator afterwards (terrain, pushes, randomisation and start
  state are drawn from it at each of its resets, as in the single env).
- ``max_episode_steps`` (the registration's, as ``gymnasium.make`` applies it): a sub-env is
  truncated when its episode reaches that many steps.
- ``info``: Gymnasium's batched dict (``info[key]`` an array over envs, ``info["_" + key]`` the
  mask of envs that have it).
- ``render()``: sub-env 0 only, as a one-frame tuple (``render_mode`` goes to env 0).

Sub-env ``i`` is bit-identical to ``gymnasium.make(id, **kwargs)`` reset with the same seed
(tests/test_vector.py), whatever ``num_threads``. :class:`SB3VecEnv` adapts this env to
Stable-Baselines3's ``VecEnv`` API (SB3 takes no Gymnasium vector envs).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from bipedenv import batchstep
from bipedenv.envs.btslip_walker import BTSLIPWalkerEnv
from bipedenv.team import Team

__all__ = ["BipedVectorEnv", "SB3VecEnv", "default_threads"]


def default_threads() -> int:
    """One worker thread per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return int(value)


class _Indices:
    """The env indices ``order`` (default 0 .. n-1) handed out once each to whichever thread
    asks next."""

    def __init__(self, n: int, order: Sequence[int] | None = None) -> None:
        self._next = itertools.count()
        self._n = n
        self._order = order

    def __iter__(self) -> _Indices:
        return self

    def __next__(self) -> int:
        i = next(self._next)  # atomic under the GIL: each index goes to one thread
        if i >= self._n:
            raise StopIteration
        return i if self._order is None else self._order[i]


def _autoreset_mode(value: Any) -> AutoresetMode:
    """An ``AutoresetMode``, or its value (``"NextStep"``) or snake-case name (``"next_step"``)."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        key = value.replace("_", "").lower()
        for mode in AutoresetMode:
            if mode.value.lower() == key:
                return mode
    raise ValueError(f"unknown autoreset_mode {value!r}; valid choices: "
                     f"{[m.value for m in AutoresetMode]} (or next_step, same_step, disabled)")


class BipedVectorEnv(VectorEnv):
    """``num_envs`` bipeds in one process (see the module docstring for the semantics).

    Args:
        num_envs: number of sub-envs.
        num_threads: worker threads [None: one per core, at most ``num_envs``]; 1 steps the
            envs in the calling thread. Results do not depend on it.
        autoreset_mode: an ``AutoresetMode`` or ``"next_step"`` (default), ``"same_step"``,
            ``"disabled"``.
        max_episode_steps: truncate each episode after this many steps (None: never).
        compiled_step: step each sub-env in one GIL-free compiled call
            (:mod:`bipedenv.batchstep`) where it can; False: through its own ``step``. Results
            do not depend on it.
        **env_kwargs: the single env's kwargs (``robot``, ``action_mode``, ``terrain``, ...).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, num_threads: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 max_episode_steps: int | None = None, compiled_step: bool = True,
                 **env_kwargs: Any) -> None:
        self.num_envs = _positive_int("num_envs", num_envs)
        threads = default_threads() if num_threads is None else _positive_int(
            "num_threads", num_threads)
        self.num_threads = min(threads, self.num_envs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self._max_episode_steps = (None if max_episode_steps is None
                                   else _positive_int("max_episode_steps", max_episode_steps))
        render_mode = env_kwargs.pop("render_mode", None)
        self.envs: list[BTSLIPWalkerEnv] = [
            BTSLIPWalkerEnv(**env_kwargs, render_mode=render_mode if i == 0 else None)
            for i in range(self.num_envs)
        ]
        first = self.envs[0]
        self.render_mode = render_mode
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        n, obs_dim = self.num_envs, first.observation_space.shape[0]
        self._obs = np.zeros((n, obs_dim), dtype=first.observation_space.dtype)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._done = np.zeros(n, dtype=np.bool_)  # ended at the last step: reset at the next
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._infos: list[dict[str, Any]] = [{} for _ in range(n)]
        self._final: list[tuple[np.ndarray, dict[str, Any]] | None] = [None] * n
        if not isinstance(compiled_step, bool | np.bool_):
            raise ValueError(f"compiled_step must be True or False, got {compiled_step!r}")
        layout = batchstep.Layout(len(first.biped.info.sides), first.physics.foot_geom_ids.size,
                                  first.model.nu)
        self._steppers: list[batchstep.BatchStepper | None] = [
            batchstep.BatchStepper(env, layout) if compiled_step and batchstep.supports(env)
            else None for env in self.envs]
        self.compiled_step = any(st is not None for st in self._steppers)
        self._all_compiled = all(st is not None for st in self._steppers)
        self._draft: batchstep.InfoDraft | None = None  # the next info's, drafted in a tail
        self._act64 = (np.zeros(self.action_space.shape) if self.compiled_step
                       and batchstep.AVAILABLE else None)
        # The compiled steps' info, one record row per env (columns: batchstep.Layout), and
        # their MuJoCo warning counts; an env's entry of _infos is None while its info is
        # its row.
        self._rec = np.zeros((n, layout.width))
        self._warnings = [0] * n
        # The env's Python-side contact scan and trunk height are behind its MjData (the
        # compiled step does not write them): synced before anyone reaches into the env.
        self._stale = [False] * n
        # An env whose record row is a compiled autoreset's (its info: the reset info, no
        # reward terms), not a step's.
        self._reset_rows = np.zeros(n, dtype=np.bool_)
        self.max_episode_steps = self._max_episode_steps  # the compiled steps apply it
        self._pool = Team(self.num_threads) if self.num_threads > 1 else None
        self._has_reset = False
        self.closed = False
        self._np_random = None
        self._np_random_seed = None

    @property
    def max_episode_steps(self) -> int | None:
        return self._max_episode_steps

    @max_episode_steps.setter
    def max_episode_steps(self, value: int | None) -> None:
        self._max_episode_steps = None if value is None else _positive_int(
            "max_episode_steps", value)
        for stepper in self._steppers:
            if stepper is not None:
                stepper.set_limit(self._max_episode_steps)

    # --- the batch, per slice ----------------------------------------------------------------
    def _run(self, work: Any, *args: Any, order: Sequence[int] | None = None,
             tail: Any = None) -> None:
        """``work(indices, *args)`` over all envs (in ``order``, default 0 .. n-1);
        exceptions re-raised here.

        With a team (the caller and its workers), each thread takes the next env index from a
        shared counter until none is left (not a fixed slice each): a thread whose envs ran
        short (a walking robot is cheaper than a fallen one) takes over the rest instead of
        idling at the end of the batch step. Which thread steps an env changes nothing in it.
        ``tail()`` runs on the first thread to run out of envs (while the others finish
        theirs) or, without a team, at the end."""
        if self._pool is None:
            work(range(self.num_envs) if order is None else order, *args)
            if tail is not None:
                tail()
            return
        indices = _Indices(self.num_envs, order)
        finished = itertools.count()

        def job() -> None:
            work(indices, *args)
            if tail is not None and next(finished) == 0:
                tail()

        self._pool.run(job)

    def _step_slice(self, indices: Iterable[int], actions: np.ndarray, act64: np.ndarray,
                    mode: AutoresetMode) -> None:
        envs, limit, steppers = self.envs, self.max_episode_steps, self._steppers
        same_step = mode is AutoresetMode.SAME_STEP
        for i in indices:
            env = envs[i]
            if mode is AutoresetMode.NEXT_STEP and self._done[i]:
                self._autoreset(i)
                self._rewards[i] = 0.0
                self._terminated[i] = self._truncated[i] = False
                self._elapsed[i] = 0
                self._done[i] = False
                self._final[i] = None
                continue
            stepper = steppers[i]
            if stepper is not None:
                # one GIL-free call: obs, reward, terminated, truncated (terrain end, time
                # limit), the episode's step count, done and the info record, into row i
                self._warnings[i] = stepper.step(i, act64, self._obs, self._rewards,
                                                 self._terminated, self._truncated, self._rec,
                                                 self._elapsed, self._done)
                self._stale[i] = True
                self._infos[i] = None
                self._reset_rows[i] = False
                if same_step and self._done[i]:
                    self._final[i] = (self._obs[i].copy(), self._info_of(i))
                    self._autoreset(i)
                    self._elapsed[i] = 0
                    self._done[i] = False
                else:
                    self._final[i] = None
                continue
            obs, reward, terminated, truncated, info = env.step(actions[i])
            self._elapsed[i] += 1
            if limit is not None and self._elapsed[i] >= limit:
                truncated = True
            self._rewards[i] = reward
            self._terminated[i] = terminated
            self._truncated[i] = truncated
            done = terminated or truncated
            if mode is AutoresetMode.SAME_STEP and done:
                self._final[i] = (obs, info)
                obs, info = env.reset()
                self._elapsed[i] = 0
                done = False
            else:
                self._final[i] = None
            self._obs[i] = obs
            self._infos[i] = info
            self._done[i] = done

    def _autoreset(self, i: int) -> None:
        """Reset env i without seed or options into its rows of the batch: by its stepper's
        compiled reset where it has one (the same state, draws, observation and info; the
        env's Python-side contact scan then lags its MjData), else by ``env.reset()``."""
        stepper = self._steppers[i]
        if stepper is not None and stepper.resets:
            stepper.reset(i, self._obs, self._rec)  # its info: record row i
            self._infos[i] = None
            self._reset_rows[i] = True
            self._warnings[i] = 0
            self._stale[i] = True
        else:
            self._obs[i], self._infos[i] = self.envs[i].reset()
            self._stale[i] = False

    def _reset_slice(self, indices: Iterable[int], seeds: Sequence[int | None],
                     options: dict[str, Any] | None, mask: np.ndarray | None) -> None:
        for i in indices:
            if mask is not None and not mask[i]:
                continue
            self._obs[i], self._infos[i] = self.envs[i].reset(seed=seeds[i], options=options)
            self._reset_rows[i] = False
            self._stale[i] = False
            self._rewards[i] = 0.0
            self._terminated[i] = self._truncated[i] = self._done[i] = False
            self._elapsed[i] = 0
            self._final[i] = None

    def _check_actions(self, actions: Any) -> np.ndarray:
        self._check_open()
        try:
            act = np.asarray(actions)
        except (TypeError, ValueError) as err:
            raise ValueError(f"actions must be a numeric array, got {actions!r}") from err
        if act.shape != self.action_space.shape:
            raise ValueError(f"actions have shape {act.shape}, expected "
                             f"{self.action_space.shape} (num_envs x actuators)")
        # A bad row must leave the whole batch untouched, so rows are checked before any env
        # steps. Finite floats pass at once (each env checks its row again when it steps); for
        # anything else the single env's own check raises its own message.
        if self._act64 is not None and act.dtype in (np.float32, np.float64):
            if batchstep.finite_into(act, self._act64):  # and the float64 rows, in one call
                return act
        elif act.dtype.kind == "f" and np.isfinite(act).all():
            if self._act64 is not None:
                self._act64[...] = act
            return act
        for i in range(self.num_envs):
            try:
                self.envs[i]._check_action(act[i])
            except (TypeError, ValueError) as err:
                raise type(err)(f"actions[{i}]: {err}") from err
        if self._act64 is not None:
            self._act64[...] = act  # cast to float64, as the single env's check converts it
        return act

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this BipedVectorEnv is closed")

    def step_batch(self, actions: Any, mode: AutoresetMode | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                              list[dict[str, Any]]]:
        """One step of every sub-env: observations, rewards, terminated, truncated (views of
        internal buffers, valid until the next call) and the per-env info dicts."""
        self._step_all(actions, mode)
        return self._obs, self._rewards, self._terminated, self._truncated, self._info_list()

    def _step_all(self, actions: Any, mode: AutoresetMode | None, draft: bool = False) -> None:
        """Step every env; ``draft``: the caller builds Gymnasium's batched info next (drafted
        in the batch step's tail)."""
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        act = self._check_actions(actions)
        # the compiled step's rows: float64, as the single env's _check_action converts them
        # (filled by the check; valid until the next step)
        act64 = self._act64 if self._act64 is not None else act
        mode = self.autoreset_mode if mode is None else mode
        order = None
        if self._pool is not None and mode is AutoresetMode.NEXT_STEP and self._done.any():
            # the envs that only reset last: a compiled reset is a fraction of a step, so the
            # thread that finishes its steps first takes them and the batch ends more evenly
            order = np.argsort(self._done, kind="stable").tolist()
        self._draft = None
        self._run(self._step_slice, act, act64, mode, order=order,
                  tail=self._draft_info if draft and self._all_compiled else None)

    def _draft_info(self) -> None:
        """The next batched info's arrays and dict, before the values (batchstep.InfoDraft):
        Python that overlaps the other threads' last GIL-free steps instead of following
        the batch step."""
        self._draft = batchstep.InfoDraft(self._steppers,  # type: ignore[arg-type]
                                          self.num_envs)

    def _info_of(self, i: int) -> dict[str, Any]:
        """Env i's info dict of the last step (built from its record row when it has one)."""
        info = self._infos[i]
        if info is None:
            stepper = self._steppers[i]
            assert stepper is not None
            info = self._infos[i] = (stepper.reset_info(self._rec[i]) if self._reset_rows[i]
                                     else stepper.info(self._rec[i], self._warnings[i]))
        return info

    def _info_list(self) -> list[dict[str, Any]]:
        return [self._info_of(i) for i in range(self.num_envs)]

    def _sync(self) -> None:
        """Bring every sub-env's Python-side state up to its MjData (before anyone reads the
        envs), and re-read the settings afterwards (a call may change them)."""
        for i, stepper in enumerate(self._steppers):
            if stepper is not None:
                if self._stale[i]:
                    stepper.sync()
                    self._stale[i] = False
                stepper.unbind()

    # --- Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        self._check_open()
        super().reset(seed=seed if isinstance(seed, int) else None)
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list has {len(seeds)} entries, expected one per env "
                                 f"(num_envs={self.num_envs})")
        options = dict(options) if options else None
        mask = None
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options.pop("reset_mask"))
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError("options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},) with at least one True")
            options = options or None
        self._run(self._reset_slice, seeds, options, mask)
        self._has_reset = True
        infos: dict[str, Any] = {}
        for i in range(self.num_envs):
            if mask is None or mask[i]:
                infos = self._add_info(infos, self._infos[i], i)
        return self._obs.copy(), infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        self._step_all(actions, None, draft=True)
        return (self._obs.copy(), self._rewards.copy(), self._terminated.copy(),
                self._truncated.copy(), self._batch_infos())

    def _batch_infos(self) -> dict[str, Any]:
        """Gymnasium's batched info (what ``_add_info`` builds env by env): straight from the
        record rows when every env took a compiled step and none has a final observation,
        one array per key when every env has the same keys and no final observation (almost
        every step), env by env otherwise."""
        no_final = self._final.count(None) == self.num_envs
        if no_final and self._all_compiled:
            infos = self._patched_batch_info()  # record rows, patched where an env holds a dict
            if infos is not None:
                return infos
        per_env = self._info_list()
        keys = per_env[0].keys()
        if not no_final or any(i.keys() != keys for i in per_env):
            infos: dict[str, Any] = {}
            for i, info in enumerate(per_env):
                final = self._final[i]
                if final is not None:
                    infos = self._add_info(
                        infos, {"final_obs": final[0], "final_info": final[1]}, i)
                infos = self._add_info(infos, info, i)
            return infos
        infos = {}
        n = self.num_envs
        for key in keys:
            first = per_env[0][key]
            if isinstance(first, np.ndarray):
                array = np.empty((n, *first.shape), dtype=first.dtype)
                for i, info in enumerate(per_env):  # row copies beat np.stack's overhead
                    array[i] = info[key]
            elif type(first) in (int, float, bool) or isinstance(first, np.number):
                array = np.array([info[key] for info in per_env], dtype=type(first))
            else:  # strings, tuples: object arrays, as _add_info makes them
                array = np.empty(n, dtype=object)
                for i, info in enumerate(per_env):
                    array[i] = info[key]  # element-wise: a tuple must stay one object
            infos[key] = array
            infos["_" + key] = np.ones(n, dtype=np.bool_)
        return infos

    def _patched_batch_info(self) -> dict[str, Any] | None:
        """The batched info of a step in which some envs hold an info dict (a NEXT_STEP
        reset's, or one already built from its record) and the rest only their record rows
        (a step's, or a compiled reset's: its reward terms zero and masked off):
        the record-row arrays with those envs' rows overwritten from their dicts, a key a
        dict lacks (a reset has no reward terms) zero and masked off, as ``_add_info`` leaves
        it. Only where each dict's keys are the record keys' leading run in order (then
        ``_add_info`` builds the same keys in the same order and dtypes); None otherwise.
        Without it, a step with any reset went env by env through ``_add_info`` — about a
        third of the torque probe's GIL-holding time (a fall every ~25 steps in each of 8
        envs)."""
        infos, n = self._infos, self.num_envs
        dicts = ([] if infos.count(None) == n else
                 [(i, info) for i, info in enumerate(infos) if info is not None])
        resets = self._reset_rows
        n_resets = int(np.count_nonzero(resets))
        if len(dicts) + n_resets >= n:
            return None  # no step's record row: the keys would be the resets' only
        draft, self._draft = self._draft, None
        if draft is None:
            draft = batchstep.InfoDraft(self._steppers, n)  # type: ignore[arg-type]
        out = draft.fill(self._rec, self._warnings, resets if n_resets else None)
        if not dicts:
            return out
        keys = list(out)[::2]  # key, "_" + key, ...
        for i, info in dicts:
            names = list(info)
            if names != keys[:len(names)]:
                return None
            for key in names:
                out[key][i] = info[key]
            for key in keys[len(names):]:
                out[key][i] = 0
                out["_" + key][i] = False
        return out

    def render(self) -> tuple[Any, ...] | None:
        """Sub-env 0's frame, as a one-element tuple (None without a render mode)."""
        self._check_open()
        if self.render_mode is None:
            return None
        return (self.envs[0].render(),)

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.close()
        for env in self.envs:
            env.close()

    # --- attribute access, as SyncVectorEnv offers it ----------------------------------------
    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of every sub-env (or read attribute ``name``)."""
        self._sync()
        out = []
        for env in self.envs:
            attr = getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        self._sync()
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs one value per env ({self.num_envs}), "
                             f"got {len(values)}")
        self._sync()
        for env, value in zip(self.envs, values, strict=True):
            setattr(env, name, value)


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> BipedVectorEnv:
    """The ids' ``vector_entry_point`` (``gymnasium.make_vec`` passes the id's kwargs)."""
    return BipedVectorEnv(num_envs=num_envs, **kwargs)


try:  # the adapter needs Stable-Baselines3 (the "train" extra)
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _SB3VecEnv
except ImportError:  # pragma: no cover - exercised only without SB3
    _SB3VecEnv = None  # type: ignore[assignment,misc]


if _SB3VecEnv is not None:

    class SB3VecEnv(_SB3VecEnv):
        """Stable-Baselines3 ``VecEnv`` over a :class:`BipedVectorEnv` (SB3's semantics: a
        finished env resets in the same step, its last observation in
        ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]`` for time limits).

        Works under ``VecMonitor``, ``VecNormalize`` and ``evaluate_policy``; ``get_attr``,
        ``set_attr`` and ``env_method`` reach the single envs."""

        def __init__(self, venv: BipedVectorEnv) -> None:
            self.venv = venv
            first = venv.envs[0]
            super().__init__(venv.num_envs, first.observation_space, first.action_space)
            self.render_mode = venv.render_mode
            self.metadata = first.metadata
            self._actions: np.ndarray | None = None

        def reset(self) -> np.ndarray:
            seeds = [None if s is None else int(s) for s in self._seeds]
            options = self._options[0] if self._options and self._options[0] else None
            if any(o != self._options[0] for o in self._options):
                raise ValueError("SB3VecEnv takes the same reset options for every env")
            obs, _ = self.venv.reset(seed=seeds, options=options)
            self.reset_infos = [dict(i) for i in self.venv._infos]
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
            venv = self.venv
            obs, rewards, terminated, truncated, per_env = venv.step_batch(
                self._actions, AutoresetMode.SAME_STEP)
            infos = []
            for i, info in enumerate(per_env):
                final = venv._final[i]
                if final is not None:
                    info = dict(final[1])
                    info["terminal_observation"] = final[0]
                    self.reset_infos[i] = per_env[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                infos.append(info)
            dones = terminated | truncated
            return obs.copy(), rewards.astype(np.float32), dones, infos

        def close(self) -> None:
            self.venv.close()

        def get_images(self) -> Sequence[np.ndarray | None]:
            return [env.render() if env.render_mode == "rgb_array" else None
                    for env in self.venv.envs]

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            self.venv._sync()
            return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            self.venv._sync()
            for i in self._get_indices(indices):
                setattr(self.venv.envs[i], attr_name, value)

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                       **method_kwargs: Any) -> list[Any]:
            self.venv._sync()
            return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
                    for i in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None
                           ) -> list[bool]:
            return [False for _ in self._get_indices(indices)]  # the sub-envs are unwrapped
