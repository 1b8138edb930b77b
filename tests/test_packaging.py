"""A wheel built from the repo, installed in a fresh venv, finds its MJCF files and controllers."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

CHECK = """
import pathlib, sys
import bipedenv, bipedenv.controllers
from bipedenv.models import ROBOTS, build_model
from bipedenv.terrain import thesis_terrain
assert pathlib.Path(bipedenv.__file__).is_relative_to(sys.prefix), bipedenv.__file__
assert pathlib.Path(bipedenv.controllers.__file__).is_relative_to(sys.prefix)
for robot in ROBOTS:
    m = build_model(robot, thesis_terrain(robot)).model
    print(robot, m.nq, m.nu)
"""


def test_wheel_installs_into_a_fresh_venv_and_builds_both_models(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(dist), str(REPO)],
        check=True, cwd=tmp_path,
    )
    wheel = next(dist.glob("bipedenv-*.whl"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    # The fresh venv takes the wheel alone; its dependencies (mujoco, numpy, ...) come from this
    # interpreter's site-packages through a .pth path line, which does not run this checkout's
    # editable-install hook.
    subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], check=True)
    purelib = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()
    Path(purelib, "_parent_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    out = subprocess.run([str(py), "-c", CHECK], check=True, capture_output=True, text=True,
                         cwd=tmp_path, env=env)
    assert "five_link 7 4" in out.stdout and "seven_link 9 6" in out.stdout


@pytest.mark.parametrize("name", ["five_link.xml", "seven_link.xml", "common.xml"])
def test_assets_are_read_through_importlib_resources(name: str) -> None:
    from bipedenv.models import mjcf_text

    assert "<mujoco" in mjcf_text(name)
