"""Terrain profiles for the planar walkers, sampled into a MuJoCo heightfield.

A terrain is a frozen, seeded description of the ground height ``z(x)`` (metres) along the
walking direction; the ground is constant across ``y``. :class:`HeightfieldGrid` fixes the
sampling (extent and resolution); :func:`sample` turns a terrain into a :class:`HeightProfile`,
which is exactly what MuJoCo collides against (the float32 hfield data scaled by the hfield's
elevation and shifted by the geom's height), so :meth:`HeightProfile.height_at` agrees with
contacts and ray casts.

Every terrain starts with flat ground at ``z = 0`` up to ``start`` so a robot can be placed and
settle before the feature begins.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from scipy.ndimage import gaussian_filter1d

from bipedenv.robots import robot_info
from bipedenv.validation import flag, integer, real

__all__ = [
    "TERRAINS",
    "Flat",
    "HeightProfile",
    "HeightfieldGrid",
    "Rough",
    "Slope",
    "Steps",
    "Terrain",
    "ThesisSine",
    "make_terrain",
    "sample",
    "thesis_terrain",
]


# Bounds on the terrain parameters: far beyond any terrain a planar walker can use, tight
# enough that no argument can make a terrain or its hfield take unbounded time or memory.
MAX_FEATURE_HEIGHT = 1.0  # m: amplitude, offset, step height
MAX_EXTENT = 2000.0  # m: patch lengths, ramps, feature starts, the grid's ends
# The Rough lattice has length / (correlation_length / 4) points: at the 5 mm hfield
# resolution (finer noise is not representable anyway) a 2 km patch is 1.6 M points.
MIN_CORRELATION_LENGTH = 0.005  # m
MAX_CORRELATION_LENGTH = 100.0  # m
MAX_FREQUENCY = 1000.0  # rad/m (the thesis patch has 20)
MIN_STEP_LENGTH = 0.01  # m: a stair tread
MAX_STEPS = 1_000_000
MAX_SLOPE_DEGREES = 45.0
# The hfield has 3 rows of ncol float32: 1 M columns is 12 MB (the default grid has 8001).
MAX_HFIELD_COLUMNS = 1_000_000
MIN_RESOLUTION = 0.001  # m


def _check_height(name: str, value: float) -> None:
    real(name, value, low=0.0, high=MAX_FEATURE_HEIGHT)


def _check_start(value: float) -> None:
    real("start", value, low=-MAX_EXTENT, high=MAX_EXTENT)


class Terrain(ABC):
    """Ground height along x. Subclasses are frozen dataclasses, registered in :data:`TERRAINS`.

    Besides its formula a kind says how it is sized by one number, the *level* of a benchmark
    cell (:mod:`bipedenv.bench`) and of ``bipedenv demo --models``: ``size_param`` is the
    parameter a level sets (None: the kind has no size), ``size_unit`` the level's unit in
    tables and figures, ``level_per_unit`` how many level units make one unit of that parameter
    (100: levels in cm of a parameter in m), ``levels`` the levels of the default benchmark grid
    and ``example_level`` the one the demo pictures.
    """

    kind: ClassVar[str]
    size_param: ClassVar[str | None] = None
    size_unit: ClassVar[str] = ""
    level_per_unit: ClassVar[float] = 1.0
    levels: ClassVar[tuple[float, ...]] = (0.0,)
    example_level: ClassVar[float] = 0.0

    @classmethod
    def grid_levels(cls, robot: str) -> tuple[float, ...]:
        """The levels of the default benchmark grid for ``robot``."""
        return cls.levels

    @classmethod
    def sized(cls, level: float, robot: str) -> dict[str, Any]:
        """The :func:`make_terrain` parameters of ``level`` for ``robot``."""
        if cls.size_param is None:
            return {}
        return {cls.size_param: level / cls.level_per_unit}

    @abstractmethod
    def heights(self, x: np.ndarray) -> np.ndarray:
        """Ground height in metres at positions ``x`` (metres), by the terrain's formula."""

    @property
    def is_random(self) -> bool:
        """Whether :meth:`reseeded` draws a different terrain (an env draws one per reset)."""
        return False

    def reseeded(self, seed: int) -> Terrain:
        """The same kind of terrain drawn with ``seed`` (deterministic terrains return self)."""
        return self


@dataclass(frozen=True)
class Flat(Terrain):
    """Flat ground at z = 0."""

    kind: ClassVar[str] = "flat"

    def heights(self, x: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(x, dtype=float))


@dataclass(frozen=True)
class ThesisSine(Terrain):
    """The thesis's rough patch ``z = max(0, offset + A sin(frequency (x - start)))``.

    Thesis: ``z(cm) = 1 + 5 sin(20 x)`` clipped to [0, 6] cm for the 5-link robot (A = 5 cm) and
    ``1 + 4 sin(20 x)`` clipped to [0, 5] cm for the 7-link robot (A = 4 cm), entered after a flat
    start. The patch spans ``[start, start + length]`` and flat ground follows; placement and length
    are ours (the thesis does not give them).
    """

    kind: ClassVar[str] = "thesis"
    size_param: ClassVar[str | None] = "amplitude"
    size_unit: ClassVar[str] = "cm"
    level_per_unit: ClassVar[float] = 100.0
    amplitude: float = 0.04
    offset: float = 0.01
    frequency: float = 20.0
    start: float = 1.5
    length: float = 25.0

    def __post_init__(self) -> None:
        _check_height("amplitude", self.amplitude)
        _check_height("offset", self.offset)
        real("frequency", self.frequency, low=0.0, high=MAX_FREQUENCY, low_open=True)
        _check_start(self.start)
        real("length", self.length, low=0.0, high=MAX_EXTENT)

    @classmethod
    def grid_levels(cls, robot: str) -> tuple[float, ...]:
        return (100.0 * thesis_terrain(robot).amplitude,)

    @classmethod
    def sized(cls, level: float, robot: str) -> dict[str, Any]:
        """The robot's thesis patch whatever the level (it has one size per robot)."""
        return {"amplitude": thesis_terrain(robot).amplitude}

    def heights(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        wave = np.sin(self.frequency * (x - self.start))
        z = np.maximum(0.0, self.offset + self.amplitude * wave)
        return np.where((x >= self.start) & (x <= self.start + self.length), z, 0.0)


@dataclass(frozen=True)
class Rough(Terrain):
    """Seeded random rough ground with heights in ``[0, amplitude]``.

    White noise on a lattice of spacing ``correlation_length / 4`` is smoothed by a Gaussian of
    standard deviation ``correlation_length`` and rescaled to span ``[0, amplitude]``; a linear
    ramp over ``ramp`` metres after ``start`` avoids a cliff at the start of the patch.
    """

    kind: ClassVar[str] = "rough"
    size_param: ClassVar[str | None] = "amplitude"
    size_unit: ClassVar[str] = "cm"
    level_per_unit: ClassVar[float] = 100.0
    levels: ClassVar[tuple[float, ...]] = (2.0, 4.0, 6.0, 8.0)
    example_level: ClassVar[float] = 4.0
    amplitude: float = 0.02
    correlation_length: float = 0.15
    seed: int = 0
    start: float = 1.5
    length: float = 30.0
    ramp: float = 0.5
    _lattice: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_height("amplitude", self.amplitude)
        real("correlation_length", self.correlation_length, low=MIN_CORRELATION_LENGTH,
             high=MAX_CORRELATION_LENGTH)
        _check_start(self.start)
        real("length", self.length, low=0.0, high=MAX_EXTENT, low_open=True)
        real("ramp", self.ramp, low=0.0, high=MAX_EXTENT)
        integer("seed", self.seed, low=0)  # numpy's generators take seeds >= 0
        spacing = self.correlation_length / 4.0
        n = int(math.ceil(self.length / spacing)) + 1
        noise = np.random.default_rng(int(self.seed)).standard_normal(n)
        smooth = gaussian_filter1d(noise, sigma=4.0, mode="reflect")
        span = float(smooth.max() - smooth.min())
        unit = (smooth - smooth.min()) / span if span > 0 else np.zeros(n)
        object.__setattr__(self, "_lattice", unit)

    @property
    def is_random(self) -> bool:
        return True

    def reseeded(self, seed: int) -> Rough:
        return replace(self, seed=int(seed))

    def heights(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        s = x - self.start
        spacing = self.correlation_length / 4.0
        lattice_x = np.arange(self._lattice.size) * spacing
        z = self.amplitude * np.interp(s, lattice_x, self._lattice)
        envelope = np.clip(s / self.ramp, 0.0, 1.0) if self.ramp > 0 else (s >= 0).astype(float)
        return np.where((s >= 0) & (s <= self.length), z * envelope, 0.0)


@dataclass(frozen=True)
class Steps(Terrain):
    """A staircase: a rise of ``height`` every ``length`` metres from ``start``.

    ``n_steps`` limits the number of rises (then the ground stays level); ``descending`` turns
    the staircase downwards.
    """

    kind: ClassVar[str] = "steps"
    size_param: ClassVar[str | None] = "height"
    size_unit: ClassVar[str] = "cm"
    level_per_unit: ClassVar[float] = 100.0
    levels: ClassVar[tuple[float, ...]] = (2.0, 4.0, 6.0)
    example_level: ClassVar[float] = 4.0
    height: float = 0.04
    length: float = 0.5
    start: float = 1.5
    n_steps: int | None = None
    descending: bool = False

    def __post_init__(self) -> None:
        _check_height("height", self.height)
        real("length", self.length, low=MIN_STEP_LENGTH, high=MAX_EXTENT)
        _check_start(self.start)
        integer("n_steps", self.n_steps, low=0, high=MAX_STEPS, none=True)
        flag("descending", self.descending)

    def heights(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        count = np.where(x >= self.start, np.floor((x - self.start) / self.length) + 1.0, 0.0)
        if self.n_steps is not None:
            count = np.minimum(count, self.n_steps)
        sign = -1.0 if self.descending else 1.0
        return sign * self.height * count


@dataclass(frozen=True)
class Slope(Terrain):
    """A constant incline of ``degrees`` (negative: downhill) from ``start``."""

    kind: ClassVar[str] = "slope"
    size_param: ClassVar[str | None] = "degrees"
    size_unit: ClassVar[str] = "deg"
    levels: ClassVar[tuple[float, ...]] = (-5.0, 5.0)
    example_level: ClassVar[float] = 5.0
    degrees: float = 5.0
    start: float = 1.5

    def __post_init__(self) -> None:
        real("degrees", self.degrees, low=-MAX_SLOPE_DEGREES, high=MAX_SLOPE_DEGREES,
             low_open=True, high_open=True)
        _check_start(self.start)

    def heights(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return math.tan(math.radians(self.degrees)) * np.maximum(0.0, x - self.start)


TERRAINS: dict[str, type[Terrain]] = {
    cls.kind: cls for cls in (Flat, ThesisSine, Rough, Steps, Slope)
}


def make_terrain(name: str, **params: Any) -> Terrain:
    """Build a terrain by name (``"flat"``, ``"thesis"``, ``"rough"``, ``"steps"``, ``"slope"``)."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; valid choices: {sorted(TERRAINS)}")
    cls = TERRAINS[name]
    valid = [f.name for f in fields(cls) if f.init]  # type: ignore[arg-type]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {unknown} for terrain {name!r}; valid parameters: {valid}"
        )
    try:
        return cls(**params)
    except ValueError as err:  # name the terrain: "start" alone does not say whose start
        raise type(err)(f"terrain {name!r}: {err}") from err


def thesis_terrain(robot: str) -> ThesisSine:
    """The thesis's sine patch for ``robot``: A = 5 cm for the 5-link, 4 cm for the 7-link."""
    # the amplitude is registry data (bipedenv.robots: pure data, so terrain stays below models)
    return ThesisSine(amplitude=robot_info(robot).thesis_amplitude)


@dataclass(frozen=True)
class HeightfieldGrid:
    """Where and how finely a terrain is sampled into the hfield.

    5 mm resolution is finer than any feature here and keeps the contact count small (SPEC §5:
    a 2 mm grid with a zero margin hits MuJoCo's contact cap; 5-10 mm differ by < 0.1 mm).
    """

    x_min: float = -2.0
    x_max: float = 38.0
    resolution: float = 0.005
    half_width: float = 0.5
    base: float = 0.2
    min_elevation: float = 0.5

    def __post_init__(self) -> None:
        real("x_min", self.x_min, low=-MAX_EXTENT, high=MAX_EXTENT)
        real("x_max", self.x_max, low=-MAX_EXTENT, high=MAX_EXTENT)
        if not self.x_max > self.x_min:
            raise ValueError(f"x_max ({self.x_max}) must exceed x_min ({self.x_min})")
        real("resolution", self.resolution, low=MIN_RESOLUTION, high=1.0)
        real("half_width", self.half_width, low=0.0, high=10.0, low_open=True)
        real("base", self.base, low=0.0, high=10.0, low_open=True)
        real("min_elevation", self.min_elevation, low=0.0, high=100.0, low_open=True)
        if self.ncol > MAX_HFIELD_COLUMNS:
            raise ValueError(
                f"the heightfield grid from x_min={self.x_min} to x_max={self.x_max} at "
                f"resolution {self.resolution} m has {self.ncol} columns; at most "
                f"MAX_HFIELD_COLUMNS = {MAX_HFIELD_COLUMNS}")

    @property
    def ncol(self) -> int:
        return int(round((self.x_max - self.x_min) / self.resolution)) + 1

    @property
    def nrow(self) -> int:
        return 3

    @property
    def xs(self) -> np.ndarray:
        return np.linspace(self.x_min, self.x_max, self.ncol)

    @property
    def spacing(self) -> float:
        """Actual distance between grid points (``resolution`` rounded to fit the extent)."""
        return (self.x_max - self.x_min) / (self.ncol - 1)


@dataclass(frozen=True)
class HeightProfile:
    """A terrain sampled onto a grid, in the form MuJoCo stores it.

    ``data`` is the normalised float32 hfield column profile, ``elevation`` the hfield's z size and
    ``z_offset`` the geom's height; the surface is ``z_offset + elevation * data``, linear between
    grid points (the rows are equal, so MuJoCo's triangles are flat across y).
    """

    terrain: Terrain
    grid: HeightfieldGrid
    data: np.ndarray
    elevation: float
    z_offset: float

    # Cached: height_at runs in control loops, and rebuilding 8000-point arrays per call dominated.
    @cached_property
    def xs(self) -> np.ndarray:
        return self.grid.xs

    @cached_property
    def surface(self) -> np.ndarray:
        return self.z_offset + self.elevation * self.data.astype(np.float64)

    def height_at(self, x: float | np.ndarray) -> float | np.ndarray:
        """Ground height under ``x`` on the surface MuJoCo collides against."""
        if isinstance(x, float | int):
            return self._height_scalar(float(x))
        z = np.interp(x, self.xs, self.surface)
        return float(z) if np.ndim(z) == 0 else z

    def _height_scalar(self, x: float) -> float:
        # The grid is uniform: index arithmetic on a Python list, ~20x cheaper than np.interp
        # on the 8000-point arrays (it runs several times per env step); same linear surface.
        values = self._surface_list
        grid = self.grid
        last = len(values) - 1
        u = (x - grid.x_min) / grid.spacing
        if u >= last:  # also +inf
            return values[last]
        if not u > 0.0:  # also -inf and NaN (a blown-up state)
            return values[0] if u == u else math.nan
        i = int(u)
        frac = u - i
        return values[i] + frac * (values[i + 1] - values[i])

    @cached_property
    def _surface_list(self) -> list[float]:
        return self.surface.tolist()

    def slope_at(self, x: float) -> float:
        """Ground slope dz/dx under ``x`` (of the grid segment containing x)."""
        xs = self.xs
        i = int(np.clip(np.searchsorted(xs, x) - 1, 0, xs.size - 2))
        surface = self.surface
        return float((surface[i + 1] - surface[i]) / (xs[i + 1] - xs[i]))


def sample(terrain: Terrain, grid: HeightfieldGrid | None = None,
           elevation: float | None = None) -> HeightProfile:
    """Sample ``terrain`` on ``grid``; ``elevation`` fixes the hfield's z scale (to re-use a model).

    The z scale is the terrain's height range, at least ``grid.min_elevation``, so a model compiled
    for one rough terrain can take another without recompiling.
    """
    grid = grid or HeightfieldGrid()
    z = np.asarray(terrain.heights(grid.xs), dtype=np.float64)
    if not np.all(np.isfinite(z)):
        raise ValueError(f"terrain {terrain!r} produced non-finite heights")
    z_min = float(z.min())
    span = float(z.max()) - z_min
    if elevation is None:
        elevation = max(span, grid.min_elevation)
    elif span > elevation * (1 + 1e-9):
        raise ValueError(
            f"terrain height range {span:.3f} m exceeds the model's hfield elevation "
            f"{elevation:.3f} m; build a new model for this terrain"
        )
    data = ((z - z_min) / elevation).astype(np.float32)
    return HeightProfile(terrain=terrain, grid=grid, data=data, elevation=float(elevation),
                         z_offset=z_min)
