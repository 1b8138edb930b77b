"""One evaluation loop for the reference controller and any trained Stable-Baselines3 model.

A *policy* is anything with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)``: :class:`bipedenv.policies.ReferencePolicy`, an SB3
model, or an SB3 model behind its saved observation normalisation (:class:`NormalizedPolicy`).
:func:`run_episode` plays one seeded episode and returns its :class:`EpisodeMetrics`;
:func:`evaluate` plays several; :func:`summarize` aggregates them. It is the one episode runner
of ``bipedenv eval``, ``bipedenv bench`` and ``baselines/benchmark_reference.py``: an episode
ends where the env ends it (its fall rule, ``info["fall"]``, and its time limit), and an
:class:`EpisodeRecorder` keeps the per-step signals that the reference benchmark's gait
metrics are computed from.

Metrics of an episode:

- ``success``: the episode reached its step limit without a fall and with a mean speed of at
  least ``min_speed`` (so standing still until the time runs out is not a success);
- ``distance``: forward hip displacement (m); ``mean_speed`` = distance / duration (m/s);
- ``cost_of_transport``: positive-and-negative mechanical work ``sum |tau * omega| dt`` over
  the motors, sampled once per env step, divided by ``m g distance`` (dimensionless; ``inf``
  when the robot did not move forward);
- ``fall``: the env's fall cause (``"contact:<geom>"``, ``"trunk_height"``, ``"trunk_pitch"``,
  ``"sim_unstable"``) or ``"none"``.

Episode ``i`` of an evaluation resets the env with ``seed + i``: every episode (and the random
terrain the env draws at reset) depends only on its seed, never on what ran before it.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import bipedenv  # noqa: F401  (registers the env ids)
from bipedenv.envs.base import BipedEnv

__all__ = [
    "DEFAULT_ENV_ID",
    "EpisodeMetrics",
    "EpisodeRecorder",
    "NormalizedPolicy",
    "Policy",
    "PRETRAINED",
    "REFERENCE",
    "RUN_FILE",
    "Summary",
    "evaluate",
    "load_policy",
    "make_env",
    "policy_env_kwargs",
    "run_episode",
    "summarize",
]

DEFAULT_ENV_ID = "BTSLIPWalker7Link-v0"
REFERENCE = "reference"
# "pretrained:NAME": a model of the registry (bipedenv.policies.pretrained_models)
PRETRAINED = "pretrained:"
# Written by bipedenv.training next to the model: algorithm, env id and env kwargs of the run.
RUN_FILE = "run.json"
# Below this mean speed an episode that survived is "standing", not walking (m/s).
MIN_SPEED = 0.2
GRAVITY = 9.81
# SB3 algorithms a saved model may come from, by the module its policy class lives in.
_ALGOS = ("ppo", "sac")


class Policy(Protocol):
    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]: ...


@dataclass(frozen=True)
class EpisodeMetrics:
    """What one episode measured (see the module docstring)."""

    seed: int
    success: bool
    distance: float
    duration: float
    mean_speed: float
    cost_of_transport: float
    fall: str
    steps: int
    episode_return: float

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        # JSON has no inf: a robot that never moved forward has no cost of transport.
        if not math.isfinite(out["cost_of_transport"]):
            out["cost_of_transport"] = None
        return out


@dataclass(frozen=True)
class Summary:
    """Aggregate of several episodes; the cost of transport averages the finite ones."""

    episodes: int
    success_rate: float
    distance_mean: float
    distance_std: float
    speed_mean: float
    cost_of_transport_mean: float | None
    return_mean: float
    falls: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize(results: Sequence[EpisodeMetrics]) -> Summary:
    if not results:
        raise ValueError("cannot summarise zero episodes")
    distance = np.array([r.distance for r in results])
    cot = [r.cost_of_transport for r in results if math.isfinite(r.cost_of_transport)]
    falls = Counter(r.fall for r in results if r.fall != "none")
    return Summary(
        episodes=len(results),
        success_rate=float(np.mean([r.success for r in results])),
        distance_mean=float(distance.mean()),
        distance_std=float(distance.std()),
        speed_mean=float(np.mean([r.mean_speed for r in results])),
        cost_of_transport_mean=float(np.mean(cot)) if cot else None,
        return_mean=float(np.mean([r.episode_return for r in results])),
        falls=dict(sorted(falls.items())),
    )


def make_env(env_id: str = DEFAULT_ENV_ID, max_episode_steps: int | None = None,
             **env_kwargs: Any) -> gym.Env:
    """``gymnasium.make`` for a bipedenv id, with a ValueError naming the ids for a wrong one."""
    ids = sorted(bipedenv.ENV_IDS)
    if env_id not in ids:
        raise ValueError(f"unknown env id {env_id!r}; valid choices: {ids}")
    if max_episode_steps is not None and max_episode_steps < 1:
        raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps!r}")
    return gym.make(env_id, max_episode_steps=max_episode_steps, **env_kwargs)


class NormalizedPolicy:
    """An SB3 model behind the observation normalisation it was trained with.

    ``normalizer`` is an unpickled :class:`stable_baselines3.common.vec_env.VecNormalize` (its
    running statistics only; it needs no env for ``normalize_obs``).
    """

    def __init__(self, model: Any, normalizer: Any = None) -> None:
        self.model = model
        self.normalizer = normalizer

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs).astype(np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic)


def _algo_of(path: Path) -> str:
    """The SB3 algorithm of a saved model, read from run.json or from the zip's policy class."""
    run = _run_info(path)
    if run.get("algo") in _ALGOS:
        return str(run["algo"])
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as err:
        raise ValueError(f"{path} is not a Stable-Baselines3 model zip: {err}") from err
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in _ALGOS:
        if f".{algo}." in module:
            return algo
    # PPO's MlpPolicy is common.policies.ActorCriticPolicy: tell it by its own settings
    if "gae_lambda" in data:
        return "ppo"
    if "buffer_size" in data:
        return "sac"
    raise ValueError(f"cannot tell the algorithm of {path} (policy module {module!r}); "
                     f"valid choices: {list(_ALGOS)}")


def _run_info(path: Path) -> dict[str, Any]:
    run = path.parent / RUN_FILE
    if not run.is_file():
        # checkpoints live one folder below the run
        run = path.parent.parent / RUN_FILE
    if run.is_file():
        return dict(json.loads(run.read_text()))
    return {}


def normalizer_path(model_path: Path) -> Path | None:
    """The VecNormalize statistics saved with ``model_path`` (final model, best model or a
    CheckpointCallback checkpoint), or None when the run did not normalise."""
    stem = model_path.stem
    candidates = [
        model_path.with_name(f"{stem}_vecnormalize.pkl"),
        # CheckpointCallback: rl_model_1000_steps.zip -> rl_model_vecnormalize_1000_steps.pkl
        model_path.with_name(stem.replace("_model_", "_model_vecnormalize_", 1) + ".pkl"),
        model_path.with_name("vecnormalize.pkl"),
    ]
    return next((c for c in candidates if c.is_file()), None)


def policy_env_kwargs(spec: str) -> tuple[str | None, dict[str, Any]]:
    """The env id and env kwargs a policy was trained with (``(None, {})`` for the reference):
    an evaluation must build the same observation and action spaces."""
    if spec == REFERENCE:
        return None, {}
    if spec.startswith(PRETRAINED):
        from bipedenv.policies import pretrained_model

        entry = pretrained_model(spec[len(PRETRAINED):])
        return entry.env_id, dict(entry.env_kwargs)
    run = _run_info(_model_path(spec))
    return run.get("env_id"), dict(run.get("env_kwargs", {}))


def _model_path(spec: str) -> Path:
    if spec.startswith(PRETRAINED):
        from bipedenv.policies import pretrained_model

        return pretrained_model(spec[len(PRETRAINED):]).model
    path = Path(spec)
    if path.suffix != ".zip":
        raise ValueError(f"policy must be {REFERENCE!r} or a path to a model .zip (or "
                         f"{PRETRAINED}NAME, see `bipedenv pretrained`), got {spec!r}")
    if not path.is_file():
        raise ValueError(f"no model file at {path}")
    return path


def load_policy(spec: str, env: gym.Env) -> Policy:
    """``"reference"`` (the analytical controller of ``env``), a saved SB3 model ``PATH.zip``
    (with its VecNormalize statistics when they were saved beside it) or ``pretrained:NAME``."""
    if spec == REFERENCE:
        from bipedenv.policies import ReferencePolicy

        return ReferencePolicy(env)
    import pickle

    from stable_baselines3 import PPO, SAC

    path = _model_path(spec)
    if spec.startswith(PRETRAINED):
        from bipedenv.policies import pretrained_model

        name = pretrained_model(spec[len(PRETRAINED):]).algo  # the registry says it
    else:
        name = _algo_of(path)
    if name not in _ALGOS:
        raise ValueError(f"unknown algorithm {name!r} for {spec}; valid choices: {list(_ALGOS)}")
    algo = {"ppo": PPO, "sac": SAC}[name]
    model = algo.load(path, device="cpu")
    if model.observation_space.shape != env.observation_space.shape:
        raise ValueError(
            f"model {path} expects observations of shape {model.observation_space.shape}, the "
            f"env gives {env.observation_space.shape}: evaluate it with the env kwargs it was "
            "trained with (action_mode, terrain_scan_points, ...)"
        )
    stats = normalizer_path(path)
    normalizer = None
    if stats is not None:
        with stats.open("rb") as fh:
            normalizer = pickle.load(fh)
        normalizer.training = False
    return NormalizedPolicy(model, normalizer)


def _biped(env: gym.Env) -> BipedEnv:
    unwrapped = env.unwrapped
    if not isinstance(unwrapped, BipedEnv):
        raise ValueError(f"the evaluation loop needs a bipedenv env, got {type(unwrapped)!r}")
    return unwrapped


class EpisodeRecorder:
    """The per-env-step signals of one episode, for metrics beyond :class:`EpisodeMetrics`
    (the reference benchmark's settling, torque bands, friction ratio, GRF peaks).

    Pass it to :func:`run_episode` (``recorder=``); :meth:`arrays` then holds one row per env
    step, read after the step from the same MuJoCo data the env and its controller use:

    - ``t`` (s); ``hip`` (x, z) of the hip site; ``com`` (x, z) of the whole robot;
      ``pitch`` (angle, rate) of the trunk;
    - ``q``, ``qd``, ``tau``: angle, rate and actuator force of each actuated joint
      (``info.actuated_joints`` order);
    - ``grf``: per side (``info.sides``), the (x, z) ground force summed over its foot contact
      geoms (decoded from the contacts: shin contacts are not in it);
    - from the reference controller's logged state (when it runs in the loop; -1 / NaN
      otherwise): ``stance`` (side index, -1 for none), ``touchdowns`` (its step count),
      ``ref_com_vel`` (its CoM velocity estimate), ``ref_pitch`` (its pitch and rate),
      ``leg_angle`` (each side's virtual-leg angle).

    As it goes, :attr:`touchdown_times` lists the start time of each step in which the
    controller counted a touchdown (``t[k - 1]``, ``t0`` at reset for row 0: the controller
    ran at that time) and :attr:`stance` is the latest stance side index.
    """

    def __init__(self, env: gym.Env) -> None:
        biped = _biped(env)
        self._biped = biped
        model = biped.model
        info = biped.biped.info
        self.sides: tuple[str, ...] = tuple(info.sides)
        self.joints: tuple[str, ...] = tuple(info.actuated_joints)
        jids = [model.joint(j).id for j in self.joints]
        trn = [int(model.actuator_trnid[a, 0]) for a in range(model.nu)]
        missing = [j for j, jid in zip(self.joints, jids, strict=True) if jid not in trn]
        if missing:
            raise ValueError(f"no actuator drives joint(s) {missing}")
        self._act = np.array([trn.index(jid) for jid in jids], dtype=int)
        # foot contact geom -> its side ("left_foot" -> left): the per-side GRF sum
        self._geom_side = np.array([self.sides.index(g.split("_", 1)[0])
                                    for g in info.foot_geoms], dtype=int)
        self.t0 = 0.0
        self.touchdown_times: list[float] = []
        self.stance = -1
        self._t_prev = 0.0
        self._touchdowns = 0
        self._rows: list[tuple[Any, ...]] = []

    def start(self, info: Mapping[str, Any]) -> None:
        """A new episode (called by :func:`run_episode` after the reset)."""
        self.t0 = self._t_prev = float(info["time"])
        self.touchdown_times = []
        self.stance = -1
        self._touchdowns = 0
        self._rows = []

    def record(self, info: Mapping[str, Any]) -> None:
        """One row, after an env step."""
        biped = self._biped
        phys, data = biped.physics, biped.data
        grf = np.zeros((len(self.sides), 2))
        np.add.at(grf, self._geom_side, phys.foot_forces())
        hip = phys.hip_position()
        n = len(self.sides)
        if biped.reference_in_loop:
            # the controller's logged state after its latest call (within this step); the env
            # has no public accessor for it, and its observation only holds the leg modes
            st = biped._reference.controller.state
            stance = self.sides.index(st.stance) if st.stance in self.sides else -1
            legs = st.legs
            angles = [legs[s].angle if s in legs else math.nan for s in self.sides]
            ref = (stance, int(st.steps), (st.com_vx, st.com_vz), (st.pitch, st.pitch_rate),
                   angles)
        else:
            ref = (-1, 0, (math.nan, math.nan), (math.nan, math.nan), [math.nan] * n)
        if ref[1] != self._touchdowns:
            self._touchdowns = ref[1]
            self.touchdown_times.append(self._t_prev)
        self.stance = ref[0]
        t = float(info["time"])
        self._t_prev = t
        self._rows.append((t, hip, phys.com(), (phys.pitch, phys.pitch_rate),
                           data.qpos[phys.joint_qpos].copy(), data.qvel[phys.joint_dof].copy(),
                           data.actuator_force[self._act].copy(), grf, *ref))

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows as arrays, one per signal (see the class docstring)."""
        names = ("t", "hip", "com", "pitch", "q", "qd", "tau", "grf", "stance", "touchdowns",
                 "ref_com_vel", "ref_pitch", "leg_angle")
        nj, ns = len(self.joints), len(self.sides)
        shapes = {"t": (), "hip": (2,), "com": (2,), "pitch": (2,), "q": (nj,), "qd": (nj,),
                  "tau": (nj,), "grf": (ns, 2), "stance": (), "touchdowns": (),
                  "ref_com_vel": (2,), "ref_pitch": (2,), "leg_angle": (ns,)}
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(names):
            dtype = int if name in ("stance", "touchdowns") else float
            values = [row[i] for row in self._rows]
            out[name] = (np.array(values, dtype=dtype) if values
                         else np.zeros((0, *shapes[name]), dtype=dtype))
        return out


def run_episode(env: gym.Env, policy: Policy, seed: int, *, min_speed: float = MIN_SPEED,
                deterministic: bool = True,
                on_step: Callable[[dict[str, Any]], None] | None = None,
                recorder: EpisodeRecorder | None = None,
                before_step: Callable[[BipedEnv], None] | None = None,
                stop: Callable[[dict[str, Any]], bool] | None = None) -> EpisodeMetrics:
    """Play one episode from ``env.reset(seed=seed)`` to its end; ``on_step(info)`` sees every
    step's info (figures, traces), ``recorder`` keeps its signals.

    The env ends the episode: a fall (its ``info["fall"]``) terminates it, its time limit or
    the terrain's end truncates it. ``before_step(env)`` runs before every env step (the
    reference benchmark's perturbations that the env's push schedule cannot express: on the
    stance foot, at a gait phase). ``stop(info)`` True ends the episode after that step like a
    time limit (the reference benchmark's "N touchdowns").
    """
    biped = _biped(env)
    obs, info = env.reset(seed=int(seed))
    x0, t0 = float(info["x_position"]), float(info["time"])
    if recorder is not None:
        recorder.start(info)
    data = biped.data
    work = 0.0
    total = 0.0
    steps = 0
    fall = "none"
    state: Any = None
    episode_start = np.ones((1,), dtype=bool)
    truncated = terminated = False
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start,
                                       deterministic=deterministic)
        episode_start = np.zeros((1,), dtype=bool)
        if before_step is not None:
            before_step(biped)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        total += float(reward)
        work += float(np.sum(np.abs(data.actuator_force * data.actuator_velocity))) * biped.dt
        if recorder is not None:
            recorder.record(info)
        if on_step is not None:
            on_step(info)
        if terminated:
            fall = str(info.get("fall") or "terminated")
        elif stop is not None and not truncated and stop(info):
            truncated = True
    distance = float(info["x_position"]) - x0
    duration = float(info["time"]) - t0
    speed = distance / duration if duration > 0 else 0.0
    weight = biped.physics.total_mass * GRAVITY
    cot = work / (weight * distance) if distance > 0 else math.inf
    return EpisodeMetrics(
        seed=int(seed),
        success=bool(truncated and not terminated and speed >= min_speed),
        distance=distance,
        duration=duration,
        mean_speed=speed,
        cost_of_transport=cot,
        fall=fall,
        steps=steps,
        episode_return=total,
    )


def evaluate(
    policy: str | Policy,
    env_id: str | None = None,
    episodes: int = 10,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    max_episode_steps: int | None = None,
    seeds: Iterable[int] | None = None,
    min_speed: float = MIN_SPEED,
    progress: bool = False,
) -> list[EpisodeMetrics]:
    """Play ``episodes`` episodes (seeds ``seed .. seed + episodes - 1``, or ``seeds``).

    ``policy``: ``"reference"``, a model path, or a policy object. For a model path, the env
    id (unless ``env_id`` is given) and env kwargs it was trained with come first and
    ``env_kwargs`` override them. Without either, the env is :data:`DEFAULT_ENV_ID`.
    """
    kwargs: dict[str, Any] = {}
    if isinstance(policy, str):
        trained_id, trained = policy_env_kwargs(policy)
        env_id = env_id or trained_id
        kwargs.update(trained)
    env_id = env_id or DEFAULT_ENV_ID
    kwargs.update(env_kwargs or {})
    if seeds is not None:
        seed_list = [int(s) for s in seeds]
    else:
        seed_list = [seed + i for i in range(episodes)]
    if not seed_list:
        raise ValueError("episodes must be >= 1")
    env = make_env(env_id, max_episode_steps=max_episode_steps, **kwargs)
    try:
        agent = load_policy(policy, env) if isinstance(policy, str) else policy
        iterator: Iterable[int] = seed_list
        if progress:
            from tqdm import tqdm

            iterator = tqdm(seed_list, desc="episodes", unit="ep")
        return [run_episode(env, agent, s, min_speed=min_speed) for s in iterator]
    finally:
        env.close()
