"""A side-by-side video of one push-task episode where the reference falls and a trained policy
does not.

    python baselines/side_by_side.py --env-id BTSLIPWalker5LinkPush-v0 \\
        --policy runs/push5-command-s0/model.zip [--seed 2000000] [--tries 100]

The episode: by default the push task itself (its random pushes; they come from the env's
generator, so both policies get the same pushes on a seed), searched over seeds ``--seed``,
``--seed + 1``, ... (the held-out set 2,000,000+ by default) for the first where the reference
falls and the policy survives the whole episode. ``--from-eval REF.json POLICY.json`` (two
``bipedenv eval --json`` outputs on the same seeds) picks that seed from them instead of
rolling out. ``--push-time T --impulse J [--direction backward]`` replaces the random pushes by
one explicit horizontal trunk push (``--duration`` s) and searches seeds for it.

Both episodes are then rendered (rgb_array, the env's tracking camera) and written as one mp4:
reference on the left, the policy on the right, each labelled, the reference's last frame held
after its fall. The seed and the pushes are printed.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import bipedenv
from bipedenv.envs.pushes import Push
from bipedenv.evaluation import REFERENCE, load_policy, make_env, policy_env_kwargs, run_episode

PUSH_TASKS = ("BTSLIPWalkerPush-v0", "BTSLIPWalker5LinkPush-v0")
DIRECTIONS = {"backward": -1.0, "forward": 1.0}


@dataclass
class Episode:
    """One rollout: whether it fell (and when), the pushes it got, its frames."""

    fell: bool
    fall: str
    end_time: float
    pushes: list[tuple[float, tuple[float, float]]] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    frame_times: list[float] = field(default_factory=list)
    frame_push: list[float] = field(default_factory=list)  # horizontal push force at the frame


def env_kwargs(spec: str, env_id: str, pushes: Sequence[Push] | None) -> dict[str, Any]:
    """The policy's run kwargs (or none for the reference), with the explicit pushes (the
    random ones off) when given."""
    trained_id, trained = policy_env_kwargs(spec)
    if trained_id is not None and trained_id != env_id:
        raise ValueError(f"policy {spec} was trained on {trained_id}, not {env_id}")
    kwargs = dict(trained)
    if pushes is not None:
        kwargs.update(push_rate=0.0, pushes=list(pushes))
    return kwargs


def rollout(spec: str, env_id: str, seed: int, pushes: Sequence[Push] | None = None,
            fps: int | None = None, size: tuple[int, int] = (400, 300)) -> Episode:
    """Play ``spec`` on ``seed``; with ``fps``, keep a frame every 1/fps s."""
    render = ({"render_mode": "rgb_array", "width": size[0], "height": size[1]}
              if fps else {})
    env = make_env(env_id, **env_kwargs(spec, env_id, pushes), **render)
    try:
        policy = load_policy(spec, env)
        dt = env.unwrapped.dt
        every = max(1, int(round(1.0 / (fps * dt)))) if fps else 0
        ep = Episode(False, "none", 0.0)
        state = {"steps": 0, "pushed": False}

        def on_step(info: dict[str, Any]) -> None:
            state["steps"] += 1
            fx, fz = (float(v) for v in info["push_force"])
            pushed = fx != 0.0 or fz != 0.0
            if pushed and not state["pushed"]:  # a push starts during this step
                ep.pushes.append((round(float(info["time"]) - dt, 3), (fx, fz)))
            state["pushed"] = pushed
            if every and state["steps"] % every == 1 % every:
                ep.frames.append(np.asarray(env.render()).copy())
                ep.frame_times.append(float(info["time"]))
                ep.frame_push.append(fx)

        metrics = run_episode(env, policy, seed, on_step=on_step)
        ep.fell = metrics.fall != "none"
        ep.fall = metrics.fall
        ep.end_time = metrics.duration
        return ep
    finally:
        env.close()


# --- frames ----------------------------------------------------------------------------------
def label_frame(frame: np.ndarray, lines: Sequence[str], color: tuple[int, int, int]
                = (255, 255, 255)) -> np.ndarray:
    """``frame`` with text lines in its top-left corner (on a dark strip, to read on the sky)."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(np.ascontiguousarray(frame[..., :3]).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    try:
        font: Any = ImageFont.load_default(size=max(10, img.height // 18))
    except TypeError:  # Pillow < 10.1: one fixed size
        font = ImageFont.load_default()
    step = max(12, img.height // 15)
    draw.rectangle((0, 0, img.width, 4 + step * len(lines)), fill=(0, 0, 0))
    for k, text in enumerate(lines):
        draw.text((4, 2 + k * step), text, fill=color, font=font)
    return np.asarray(img)


def pair_frames(left: Sequence[np.ndarray], right: Sequence[np.ndarray]
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Frame pairs as long as the longer side; the shorter one holds its last frame."""
    if not left or not right:
        raise ValueError("both sides need at least one frame")
    n = max(len(left), len(right))
    return [(left[min(k, len(left) - 1)], right[min(k, len(right) - 1)]) for k in range(n)]


def compose(left: np.ndarray, right: np.ndarray, gap: int = 8) -> np.ndarray:
    """Two frames of the same height side by side with a black gap between them (8 px: two
    sides of a multiple of 8 give a width the encoder takes as it is)."""
    if left.shape[0] != right.shape[0]:
        raise ValueError(f"frames need the same height, got {left.shape} and {right.shape}")
    bar = np.zeros((left.shape[0], gap, 3), dtype=np.uint8)
    return np.concatenate([left[..., :3].astype(np.uint8), bar,
                           right[..., :3].astype(np.uint8)], axis=1)


def annotated(ep: Episode, name: str) -> list[np.ndarray]:
    """Each frame with the policy name, the time, the push (arrow) and, held after the
    end, the fall."""
    out = []
    for frame, t, fx in zip(ep.frames, ep.frame_times, ep.frame_push, strict=True):
        push = ""
        if fx:
            push = f"  push {'<-' if fx < 0 else '->'} {abs(fx):.0f} N"
        out.append(label_frame(frame, [f"{name}", f"t = {t:4.1f} s{push}"]))
    if ep.fell and out:
        out[-1] = label_frame(ep.frames[-1], [name, f"FELL at {ep.end_time:.1f} s ({ep.fall})"],
                              color=(255, 80, 80))
    return out


def write_video(path: Path, left: Sequence[np.ndarray], right: Sequence[np.ndarray],
                fps: int) -> int:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    pairs = pair_frames(left, right)
    with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8,
                            ffmpeg_params=["-crf", "28"]) as writer:
        for a, b in pairs:
            writer.append_data(compose(a, b))
    return len(pairs)


# --- the search ------------------------------------------------------------------------------
def seed_from_eval(ref_json: Path, pol_json: Path) -> int | None:
    """The first seed (in the reference file's order) where the reference fell and the
    policy did not, from two ``bipedenv eval --json`` outputs."""
    def falls(path: Path) -> dict[int, str]:
        try:
            data = json.loads(path.read_text())
            return {int(e["seed"]): str(e["fall"]) for e in data["episodes"]}
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise SystemExit(f"side_by_side: error: {path}: not a 'bipedenv eval --json' "
                             f"output ({err})") from None

    ref, pol = falls(ref_json), falls(pol_json)
    for seed, fall in ref.items():
        if fall != "none" and pol.get(seed) == "none":
            return seed
    return None


def search(spec: str, env_id: str, seed: int, tries: int,
           pushes: Sequence[Push] | None) -> int | None:
    for s in range(seed, seed + tries):
        ref = rollout(REFERENCE, env_id, s, pushes)
        if not ref.fell:
            continue
        pol = rollout(spec, env_id, s, pushes)
        print(f"seed {s}: reference fell at {ref.end_time:.2f} s ({ref.fall}), policy "
              f"{'fell' if pol.fell else 'survived'}", flush=True)
        if not pol.fell:
            return s
    return None


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", required=True, choices=PUSH_TASKS)
    p.add_argument("--policy", required=True,
                   help="the trained model: a .zip or pretrained:NAME (bipedenv pretrained)")
    p.add_argument("--label", default="residual", help="the policy's label in the video")
    p.add_argument("--seed", type=int, default=2_000_000, help="first seed to try")
    p.add_argument("--tries", type=int, default=100, help="seeds to try at most")
    p.add_argument("--from-eval", nargs=2, type=Path, metavar=("REF_JSON", "POLICY_JSON"),
                   help="pick the seed from two 'bipedenv eval --json' outputs")
    p.add_argument("--push-time", type=float, help="one explicit push at this time (s) "
                   "instead of the task's random pushes")
    p.add_argument("--impulse", type=float, help="its impulse (N s)")
    p.add_argument("--direction", choices=list(DIRECTIONS), default="backward")
    p.add_argument("--duration", type=float, default=0.2, help="its duration (s)")
    p.add_argument("--fps", type=int, default=25)
    p.add_argument("--width", type=int, default=400, help="width of each side (px)")
    p.add_argument("--height", type=int, default=300)
    p.add_argument("--out", type=Path, help="default docs/videos/push_recovery_<robot>.mp4")
    args = p.parse_args(argv)
    if args.policy == REFERENCE:
        p.error("--policy must be a trained model (a .zip or pretrained:NAME): the reference "
                "is the left side already")
    try:
        policy_env_kwargs(args.policy)  # a model .zip or a shipped pretrained:NAME
    except ValueError as err:
        p.error(f"--policy: {err}")
    if (args.push_time is None) != (args.impulse is None):
        p.error("--push-time and --impulse go together")
    if args.from_eval and args.push_time is not None:
        p.error("--from-eval picks a task episode (random pushes): no --push-time with it")
    if args.tries < 1 or args.fps < 1 or args.width < 16 or args.height < 16:
        p.error("--tries and --fps must be >= 1, --width and --height >= 16")
    if args.impulse is not None and not (args.impulse > 0 and 0 < args.duration <= 1):
        p.error("--impulse must be > 0 and --duration in (0, 1] s")
    import torch

    torch.set_num_threads(1)
    pushes = None
    if args.push_time is not None:
        pushes = [Push(time=args.push_time, force=(DIRECTIONS[args.direction] * args.impulse
                                                   / args.duration, 0.0),
                       duration=args.duration, body="trunk")]
    if args.from_eval:
        seed = seed_from_eval(*args.from_eval)
        where = f"in {args.from_eval[0]} / {args.from_eval[1]}"
    else:
        seed = search(args.policy, args.env_id, args.seed, args.tries, pushes)
        where = f"in seeds {args.seed}..{args.seed + args.tries - 1}"
    if seed is None:
        print(f"side_by_side: no episode {where} where the reference falls and the policy "
              "survives", file=sys.stderr)
        return 1
    size = (args.width, args.height)
    ref = rollout(REFERENCE, args.env_id, seed, pushes, args.fps, size)
    pol = rollout(args.policy, args.env_id, seed, pushes, args.fps, size)
    if not ref.fell or pol.fell:
        print(f"side_by_side: seed {seed} did not replay as reference falls / policy survives "
              f"(reference {ref.fall}, policy {pol.fall})", file=sys.stderr)
        return 1
    shared = [q for q in pol.pushes if q[0] <= ref.end_time]
    if ref.pushes != shared:  # the same generator on the same seed: they should agree
        print(f"warning: the two runs got different pushes: reference {ref.pushes}, policy "
              f"{shared}", file=sys.stderr)
    robot = bipedenv.ENV_IDS[args.env_id]["robot"]
    out = args.out or Path("docs/videos") / f"push_recovery_{robot}.mp4"
    n = write_video(out, annotated(ref, "reference"), annotated(pol, args.label), args.fps)
    print(f"seed {seed} ({args.env_id}{'' if pushes else ', the task random pushes'}): "
          f"reference fell at {ref.end_time:.2f} s ({ref.fall}); {args.label} survived "
          f"{pol.end_time:.1f} s")
    each = pushes[0].duration if pushes else 0.2  # the push tasks' push_duration
    print(f"pushes (start s, to the 0.01 s step; horizontal force N; impulse over {each} s): "
          + ", ".join(f"{t:.2f} s: {f[0]:+.1f} N ({f[0] * each:+.2f} N s)"
                      for t, f in pol.pushes))
    print(f"wrote {out} ({n} frames at {args.fps} fps, {out.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
