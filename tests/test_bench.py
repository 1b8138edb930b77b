"""The benchmark grid: its composition, identical results serially, in worker processes and on
a local Ray instance, and the files it writes."""

from __future__ import annotations

import csv
import json

import pytest
import ray

from bipedenv.bench import (
    FAMILIES,
    PUSHES_NS,
    Cell,
    full_grid,
    markdown_table,
    quick_grid,
    run_cells,
    write_outputs,
)

# Two short cells: enough to compare executors without a long run.
TINY = [Cell("seven_link", "rough", 4.0, 0.0, "reference", (0, 1), max_episode_steps=80),
        Cell("five_link", "flat", 0.0, 20.0, "reference", (0,), max_episode_steps=120,
             push_time=0.3)]


def test_full_grid_has_every_terrain_push_and_ten_seeds() -> None:
    cells = full_grid()
    assert len(cells) == 2 * (1 + 1 + 4 + 3 + 2) * len(PUSHES_NS)
    rough = sorted({c.level for c in cells if c.family == "rough"})
    assert rough == [2.0, 4.0, 6.0, 8.0]
    assert sorted({c.level for c in cells if c.family == "steps"}) == [2.0, 4.0, 6.0]
    assert sorted({c.level for c in cells if c.family == "slope"}) == [-5.0, 5.0]
    assert {c.family for c in cells} == set(FAMILIES)
    assert all(len(c.seeds) >= 10 for c in cells)
    thesis = {c.robot: c.terrain() for c in cells if c.family == "thesis"}
    assert thesis["seven_link"] == ("thesis", {"amplitude": 0.04})
    assert thesis["five_link"] == ("thesis", {"amplitude": 0.05})


def test_a_push_is_a_backward_trunk_force_of_the_given_impulse() -> None:
    kwargs = Cell("seven_link", "steps", 4.0, 20.0, "reference", (0,)).env_kwargs()
    assert kwargs["terrain"] == "steps" and kwargs["terrain_kwargs"] == {"height": 0.04}
    (push,) = kwargs["pushes"]
    assert push["force"][0] * push["duration"] == pytest.approx(-20.0)
    assert Cell("seven_link", "flat", 0.0, 0.0, "reference", (0,)).env_kwargs()["pushes"] == []


def test_bad_grid_input_names_the_choices() -> None:
    with pytest.raises(ValueError, match="valid choices"):
        full_grid(families=["ice"])
    with pytest.raises(ValueError, match="valid choices"):
        full_grid(robots=["hopper"])
    with pytest.raises(ValueError, match="workers"):
        run_cells(TINY, workers=0)


def test_serial_processes_and_ray_give_identical_results() -> None:
    serial = run_cells(TINY, workers=1, progress=False)
    pooled = run_cells(TINY, workers=2, progress=False)
    # address="local": always a fresh 2-CPU instance, never a cluster someone else started
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run_cells(TINY, ray_address="local", progress=False)
    finally:
        ray.shutdown()
    assert serial == pooled == on_ray
    assert [r["robot"] for r in serial] == ["seven_link", "five_link"]
    assert len(serial[0]["episodes_detail"]) == 2


def test_outputs_csv_json_markdown_heatmap(tmp_path) -> None:
    cells = quick_grid()
    results = run_cells([cells[0], cells[2]], progress=False)  # flat and rough, no push
    paths = write_outputs(results, tmp_path)
    names = {p.name for p in paths}
    assert {"results.csv", "results.json", "results.md",
            "heatmap_seven_link_reference_rough.png"} <= names
    with (tmp_path / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and rows[0]["terrain"] == "flat" and rows[0]["success_rate"] == "1.0"
    assert json.loads((tmp_path / "results.json").read_text())[1]["level"] == 4.0
    table = markdown_table(results)
    assert table.count("\n") == 4 and "| seven_link | flat | 0 | reference | 100% |" in table
