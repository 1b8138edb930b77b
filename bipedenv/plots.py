"""Figures and pictures of the command line: the demo's traces and the robots on each terrain.

``bipedenv demo`` records an episode (:class:`bipedenv.cli.Recording`) and draws it with
:func:`demo_figures`; ``bipedenv demo --models`` renders every robot on every registered terrain
kind with :func:`model_pictures`. Matplotlib and imageio are imported when a function runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["demo_figures", "model_pictures"]


def demo_figures(rec: Any, names: Sequence[str], out: Path) -> list[Path]:
    """``com.png`` (CoM height and forward speed), ``torques.png`` (each motor in ``names``)
    and ``grf.png`` (each foot's x and z ground force) in ``out`` from a recording with the
    per-step lists ``time``, ``com``, ``com_velocity``, ``torques`` and ``grf``."""
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.array(rec.time)
    com, vel = np.array(rec.com), np.array(rec.com_velocity)
    torques, grf = np.array(rec.torques), np.array(rec.grf)
    paths = []
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    ax1.plot(t, com[:, 1])
    ax1.set_ylabel("CoM height (m)")
    ax2.plot(t, vel[:, 0])
    ax2.set_ylabel("CoM forward speed (m/s)")
    ax2.set_xlabel("time (s)")
    paths.append(out / "com.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(names):
        ax.plot(t, torques[:, i], label=name, lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("motor torque (N m)")
    ax.legend(ncol=3, fontsize=8)
    paths.append(out / "torques.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for leg, side in enumerate(("left", "right")):
        ax1.plot(t, grf[:, leg, 0], label=side, lw=0.8)
        ax2.plot(t, grf[:, leg, 1], label=side, lw=0.8)
    ax1.set_ylabel("GRF x (N)")
    ax2.set_ylabel("GRF z (N)")
    ax2.set_xlabel("time (s)")
    ax1.legend()
    paths.append(out / "grf.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def model_pictures(out: Path) -> list[dict[str, Any]]:
    """A PNG of each robot (:data:`bipedenv.models.ROBOTS`) on each terrain kind of the registry
    (:data:`bipedenv.terrain.TERRAINS`, at its ``example_level``), the feature starting just
    ahead of the robot; one row per picture: robot, kind, nq, nu, mass, hfield columns, path."""
    import imageio.v3 as iio
    import mujoco
    import numpy as np

    from bipedenv.models import ROBOTS, build_model
    from bipedenv.terrain import TERRAINS, make_terrain

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for robot in ROBOTS:
        for kind, cls in TERRAINS.items():
            terrain = make_terrain(kind, **cls.sized(cls.example_level, robot))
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
            rows.append({"robot": robot, "kind": terrain.kind, "nq": model.nq, "nu": model.nu,
                         "mass": float(model.body("trunk").subtreemass[0]),
                         "hfield": int(model.hfield_ncol[0]), "path": path})
    return rows
