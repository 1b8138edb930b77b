"""The ``bipedenv`` command line."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence
from pathlib import Path

# Headless default before mujoco loads its GL backend (``bipedenv`` sets it too).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


def _models_demo(out: Path) -> int:
    """Build both robots on every terrain kind, render a PNG of each, print a summary."""
    import imageio.v3 as iio
    import mujoco
    import numpy as np

    from bipedenv.models import ROBOTS, build_model
    from bipedenv.terrain import Flat, Rough, Slope, Steps, thesis_terrain

    out.mkdir(parents=True, exist_ok=True)
    print(f"{'robot':<11} {'terrain':<8} {'nq':>3} {'nu':>3} {'mass kg':>8} {'hfield':>10}  png")
    for robot in ROBOTS:
        for terrain in (Flat(), thesis_terrain(robot), Rough(amplitude=0.04, seed=0),
                        Steps(height=0.04), Slope(degrees=5.0)):
            # Start the feature just ahead of the robot so the picture shows it.
            if hasattr(terrain, "start"):
                terrain = dataclasses.replace(terrain, start=0.5)
            biped = build_model(robot, terrain)
            model = biped.model
            data = mujoco.MjData(model)
            x = 0.6
            data.qpos[model.joint("rootx").qposadr[0]] = x
            # rootz is the offset from the standing pose: lift it over the ground under the feet.
            data.qpos[model.joint("rootz").qposadr[0]] = float(
                np.max(biped.height_at(np.linspace(x - 0.2, x + 0.2, 41)))) + 0.005
            mujoco.mj_forward(model, data)
            with mujoco.Renderer(model, 360, 480) as renderer:
                renderer.update_scene(data, camera="track")
                pixels = renderer.render()
            path = out / f"{robot}_{terrain.kind}.png"
            iio.imwrite(path, pixels)
            print(f"{robot:<11} {terrain.kind:<8} {model.nq:>3} {model.nu:>3} "
                  f"{model.body('trunk').subtreemass[0]:>8.2f} {model.hfield_ncol[0]:>10}  {path}")
    print(f"wrote {2 * 5} PNGs to {out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bipedenv", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="render both robots on every terrain and print a summary")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    args = parser.parse_args(argv)
    if args.command == "demo":
        return _models_demo(args.out)
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
