"""Terrain arrays follow their formulas, and height_at agrees with what MuJoCo collides against."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bipedenv.models import build_model
from bipedenv.terrain import (
    TERRAINS,
    Flat,
    HeightfieldGrid,
    Rough,
    Slope,
    Steps,
    Terrain,
    ThesisSine,
    make_terrain,
    sample,
    thesis_terrain,
)

ALL: list[Terrain] = [
    Flat(),
    ThesisSine(amplitude=0.05),
    Rough(amplitude=0.04, correlation_length=0.2, seed=3),
    Steps(height=0.04, length=0.5),
    Slope(degrees=-5.0),
]


def test_thesis_sine_formula_and_robot_amplitudes() -> None:
    t = thesis_terrain("five_link")
    x = np.linspace(t.start, t.start + t.length, 2001)
    expected = np.maximum(0.0, 0.01 + 0.05 * np.sin(20.0 * (x - t.start)))
    np.testing.assert_allclose(t.heights(x), expected, atol=1e-12)
    assert t.heights(x).max() == pytest.approx(0.06, abs=1e-5)  # 0-6 cm for the 5-link
    assert thesis_terrain("seven_link").heights(x).max() == pytest.approx(0.05, abs=1e-5)
    assert np.all(t.heights(np.array([0.0, t.start - 1e-6, t.start + t.length + 0.01])) == 0)
    with pytest.raises(ValueError, match="valid choices"):
        thesis_terrain("three_link")


def test_steps_and_slope_formulas() -> None:
    s = Steps(height=0.02, length=0.4, start=1.0, n_steps=3)
    np.testing.assert_allclose(s.heights(np.array([0.9, 1.0, 1.39, 1.41, 1.81, 5.0])),
                               [0, 0.02, 0.02, 0.04, 0.06, 0.06])
    d = Steps(height=0.02, length=0.4, start=1.0, descending=True)
    assert d.heights(np.array([1.5]))[0] == pytest.approx(-0.04)
    sl = Slope(degrees=5.0, start=1.0)
    assert sl.heights(np.array([3.0]))[0] == pytest.approx(2.0 * math.tan(math.radians(5.0)))
    assert sl.heights(np.array([0.5]))[0] == 0.0


def test_rough_is_bounded_seeded_and_correlated() -> None:
    a = Rough(amplitude=0.04, correlation_length=0.2, seed=1)
    x = np.linspace(a.start, a.start + a.length, 20001)
    z = a.heights(x)
    assert z.min() >= 0.0 and z.max() <= 0.04 + 1e-12
    assert z.max() > 0.03  # the amplitude is actually reached
    again = Rough(amplitude=0.04, correlation_length=0.2, seed=1)
    np.testing.assert_array_equal(z, again.heights(x))
    assert not np.array_equal(z, a.reseeded(2).heights(x))
    assert a.is_random and not Flat().is_random
    # Correlated: neighbours 1 cm apart differ far less than the amplitude.
    assert np.abs(np.diff(a.heights(np.arange(3.0, 20.0, 0.01)))).max() < 0.01


@pytest.mark.parametrize("ramp", [0.5, 1.3])
def test_rough_ramps_linearly_into_the_patch(ramp: float) -> None:
    """Documented: a linear ramp over ``ramp`` metres after ``start``. Zero ground before the
    patch, the ramp factor (height over the unramped height of the same seed) rising from 0 to 1
    as (x - start) / ramp, the full heights after the ramp and flat ground after the patch."""
    kw = dict(amplitude=0.05, correlation_length=0.2, seed=7, start=2.0, length=6.0)
    ramped, full = Rough(**kw, ramp=ramp), Rough(**kw, ramp=0.0)
    start, end = kw["start"], kw["start"] + kw["length"]
    before = np.linspace(-5.0, start - 1e-9, 500)
    assert not ramped.heights(before).any()
    x = np.linspace(start, start + ramp, 2001)
    z, z_full = ramped.heights(x), full.heights(x)
    assert z_full.max() > 0.01  # there is ground to ramp
    ok = z_full > 1e-4
    factor = z[ok] / z_full[ok]
    np.testing.assert_allclose(factor, (x[ok] - start) / ramp, rtol=1e-9, atol=1e-12)
    assert np.all(np.diff(factor) >= -1e-12) and factor[0] < 0.05 and factor[-1] > 0.99
    after = np.linspace(start + ramp, end, 4001)
    np.testing.assert_allclose(ramped.heights(after), full.heights(after), rtol=1e-12, atol=0)
    assert ramped.heights(after).max() > 0.9 * kw["amplitude"]  # the full amplitude is there
    assert not ramped.heights(np.linspace(end + 1e-9, end + 5.0, 500)).any()


def test_make_terrain_by_name_and_bad_input() -> None:
    assert set(TERRAINS) == {"flat", "thesis", "rough", "steps", "slope"}
    assert make_terrain("rough", amplitude=0.06, seed=4) == Rough(amplitude=0.06, seed=4)
    with pytest.raises(ValueError, match="valid choices.*flat"):
        make_terrain("lava")
    with pytest.raises(ValueError, match="valid parameters"):
        make_terrain("steps", hieght=0.1)
    with pytest.raises(ValueError, match="amplitude"):
        Rough(amplitude=-1.0)
    with pytest.raises(ValueError, match="degrees"):
        Slope(degrees=80.0)


@pytest.mark.parametrize("terrain", ALL, ids=lambda t: t.kind)
def test_sampled_profile_matches_formula(terrain: Terrain) -> None:
    profile = sample(terrain)
    np.testing.assert_allclose(profile.surface, terrain.heights(profile.xs), atol=1e-6)


@pytest.mark.parametrize("terrain", ALL, ids=lambda t: t.kind)
def test_height_at_agrees_with_mujoco_ray(terrain: Terrain) -> None:
    biped = build_model("five_link", terrain)
    model = biped.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    grid = biped.profile.grid
    rng = np.random.default_rng(11)
    geomid = np.zeros(1, dtype=np.int32)
    terrain_id = model.geom("terrain").id
    for x, y in zip(rng.uniform(grid.x_min + 0.1, grid.x_max - 0.1, 100),
                    rng.uniform(-0.3, 0.3, 100), strict=True):
        top = 10.0
        dist = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]),
                             None, 1, model.body("trunk").id, geomid)
        assert geomid[0] == terrain_id
        assert abs((top - dist) - biped.height_at(x)) < 1e-3


def test_set_terrain_rewrites_the_compiled_model() -> None:
    biped = build_model("seven_link", Rough(amplitude=0.04, seed=0))
    new = Rough(amplitude=0.04, seed=9)
    biped.set_terrain(new)
    data = mujoco.MjData(biped.model)
    mujoco.mj_forward(biped.model, data)
    x = 4.321
    dist = mujoco.mj_ray(biped.model, data, np.array([x, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, -1, np.zeros(1, dtype=np.int32))
    assert abs((5.0 - dist) - new.heights(np.array([x]))[0]) < 1e-3
    assert biped.terrain == new
    with pytest.raises(ValueError, match="elevation"):
        biped.set_terrain(Slope(degrees=10.0))


def test_grid_validation() -> None:
    with pytest.raises(ValueError, match="x_max"):
        HeightfieldGrid(x_min=1.0, x_max=0.0)
    assert HeightfieldGrid(resolution=0.01).ncol == 4001


@pytest.mark.parametrize("terrain", ALL, ids=lambda t: t.kind)
def test_scalar_height_lookup_equals_the_interpolation(terrain: Terrain) -> None:
    profile = sample(terrain, HeightfieldGrid(resolution=0.0071))  # spacing != resolution
    xs = np.random.default_rng(5).uniform(-3.0, 40.0, 2000)
    vector = profile.height_at(xs)
    scalar = np.array([profile.height_at(float(x)) for x in xs])
    np.testing.assert_allclose(scalar, vector, rtol=0, atol=1e-12)


def test_every_kind_is_sized_for_the_benchmark_and_the_demo() -> None:
    """bench and demo --models read each kind's size from the registry: every level a kind
    declares builds that kind, in its unit (levels in cm of a parameter in m)."""
    from bipedenv.models import ROBOTS

    for kind, cls in TERRAINS.items():
        for robot in ROBOTS:
            for level in (*cls.grid_levels(robot), cls.example_level):
                assert make_terrain(kind, **cls.sized(level, robot)).kind == kind
    assert TERRAINS["flat"].sized(0.0, "seven_link") == {}
    assert TERRAINS["rough"].sized(4.0, "seven_link") == {"amplitude": 0.04}
    assert TERRAINS["steps"].sized(2.0, "five_link") == {"height": 0.02}
    assert TERRAINS["slope"].sized(-5.0, "five_link") == {"degrees": -5.0}
    for robot in ROBOTS:
        amplitude = thesis_terrain(robot).amplitude
        assert TERRAINS["thesis"].grid_levels(robot) == (100.0 * amplitude,)
        assert TERRAINS["thesis"].sized(0.0, robot) == {"amplitude": amplitude}
