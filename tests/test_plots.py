"""bipedenv.plots: the CLI's figures, drawn outside the CLI."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from bipedenv.models import ROBOTS
from bipedenv.plots import demo_figures, model_pictures
from bipedenv.terrain import TERRAINS


def test_model_pictures_cover_every_robot_and_terrain_kind(tmp_path: Path) -> None:
    rows = model_pictures(tmp_path)
    assert [(r["robot"], r["kind"]) for r in rows] == [
        (robot, kind) for robot in ROBOTS for kind in TERRAINS]
    for r in rows:
        assert r["path"].stat().st_size > 0 and r["mass"] > 0


def test_demo_figures_from_any_recording(tmp_path: Path) -> None:
    n = 50
    t = np.linspace(0.0, 0.5, n)
    rec = SimpleNamespace(time=list(t), com=[np.array([0.1 * x, 0.9]) for x in t],
                          com_velocity=[np.array([0.8, 0.0]) for _ in t],
                          torques=[np.zeros(4) for _ in t], grf=[np.ones((2, 2)) for _ in t])
    paths = demo_figures(rec, ["a", "b", "c", "d"], tmp_path)
    assert [p.name for p in paths] == ["com.png", "torques.png", "grf.png"]
    assert all(p.stat().st_size > 0 for p in paths)
