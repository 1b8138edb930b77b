"""Assemble a robot (MJCF shipped in the package) and a terrain (hfield) into a MuJoCo model.

The MJCF files are read through :mod:`importlib.resources`, so the models build the same from a
checkout, an editable install or a wheel. The terrain is attached with :class:`mujoco.MjSpec`; a
compiled model can take a new terrain of the same extent in place (:meth:`BipedModel.set_terrain`)
so an env can draw a new terrain per reset without recompiling.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from bipedenv.robots import ROBOTS, Robot, robot_info
from bipedenv.terrain import Flat, HeightfieldGrid, HeightProfile, Terrain, sample
from bipedenv.validation import real

__all__ = [
    "MAX_FRICTION", "ROBOTS", "BipedModel", "RobotInfo", "build_model", "build_spec", "mjcf_text",
    "robot_info",
]

_ASSET_PACKAGE = "bipedenv.assets.mjcf"
_INCLUDES = ("common.xml",)
TERRAIN_NAME = "terrain"
# Ground friction coefficients are checked against (0, MAX_FRICTION]: rubber on concrete is
# about 1; far larger values only make MuJoCo's contact solve ill-conditioned.
MAX_FRICTION = 10.0
# Terrain contacts: the terrain geom has the higher priority, so its friction and contact
# parameters decide every foot contact (MuJoCo otherwise takes the max friction of the pair).
_TERRAIN_PRIORITY = 1


# The robot registry lives in bipedenv.robots (pure data, also read by the controllers and the
# terrain module); these names are kept here for the models' users.
RobotInfo = Robot


def mjcf_text(name: str) -> str:
    """Text of a packaged MJCF file, e.g. ``"five_link.xml"`` or ``"common.xml"``."""
    return resources.files(_ASSET_PACKAGE).joinpath(name).read_text(encoding="utf-8")


def _robot_spec(robot: str) -> mujoco.MjSpec:
    info = robot_info(robot)
    includes = {inc: mjcf_text(inc).encode() for inc in _INCLUDES}
    return mujoco.MjSpec.from_string(mjcf_text(info.mjcf), include=includes)


def _add_terrain(spec: mujoco.MjSpec, profile: HeightProfile, friction: float) -> None:
    grid = profile.grid
    half_length = 0.5 * (grid.x_max - grid.x_min)
    rows = np.tile(profile.data, grid.nrow)  # equal rows: the ground is constant across y
    spec.add_hfield(
        name=TERRAIN_NAME,
        nrow=grid.nrow,
        ncol=grid.ncol,
        size=[half_length, grid.half_width, profile.elevation, grid.base],
        userdata=rows.tolist(),
    )
    spec.worldbody.add_geom(
        name=TERRAIN_NAME,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=TERRAIN_NAME,
        pos=[grid.x_min + half_length, 0.0, profile.z_offset],
        material="terrain",
        contype=1,
        conaffinity=0,
        condim=3,
        priority=_TERRAIN_PRIORITY,
        friction=[friction, 0.005, 0.0001],
        solref=[0.004, 1.0],
        solimp=[0.9, 0.99, 0.001, 0.5, 2.0],
        margin=0.0,
        gap=0.0,
    )


def build_spec(robot: str, profile: HeightProfile, friction: float = 1.0) -> mujoco.MjSpec:
    """The uncompiled robot + terrain, for callers that add to the scene before compiling.

    After ``compile()`` the hfield holds the compiler's [0, 1]-rescaled data; call
    :meth:`BipedModel.set_terrain` (as :func:`build_model` does) to write the exact profile.
    """
    _check_friction(friction)
    spec = _robot_spec(robot)
    _add_terrain(spec, profile, friction)
    return spec


@dataclass
class BipedModel:
    """A compiled robot + terrain, with the terrain's height profile and the robot's names."""

    info: RobotInfo
    model: mujoco.MjModel
    profile: HeightProfile
    friction: float

    @property
    def robot(self) -> str:
        return self.info.name

    @property
    def terrain(self) -> Terrain:
        return self.profile.terrain

    def height_at(self, x: float | np.ndarray) -> float | np.ndarray:
        return self.profile.height_at(x)

    def set_terrain(self, terrain: Terrain) -> HeightProfile:
        """Write ``terrain`` into the compiled model's hfield (same grid and z scale).

        Raises ValueError when its height range does not fit the compiled z scale. A renderer
        holding this model must re-upload the hfield (``mjr_uploadHField``) to show it.
        """
        profile = sample(terrain, self.profile.grid, elevation=self.profile.elevation)
        hfield = self.model.hfield(TERRAIN_NAME)
        grid = profile.grid
        self.model.hfield_data[hfield.adr[0]: hfield.adr[0] + grid.nrow * grid.ncol] = np.tile(
            profile.data, grid.nrow
        )
        self.model.geom(TERRAIN_NAME).pos[2] = profile.z_offset
        self.profile = profile
        return profile

    def set_friction(self, friction: float) -> None:
        _check_friction(friction)
        self.model.geom(TERRAIN_NAME).friction[0] = friction
        self.friction = friction


def _check_friction(friction: float) -> None:
    real("friction", friction, low=0.0, high=MAX_FRICTION, low_open=True)


def build_model(
    robot: str,
    terrain: Terrain | None = None,
    *,
    friction: float = 1.0,
    grid: HeightfieldGrid | None = None,
    timestep: float | None = None,
) -> BipedModel:
    """Compile ``robot`` on ``terrain`` (flat by default) with ground ``friction``.

    ``timestep`` overrides the model's 1 ms step (must be <= 1 ms, the thesis's step).
    """
    info = robot_info(robot)
    _check_friction(friction)
    terrain = terrain if terrain is not None else Flat()
    if not isinstance(terrain, Terrain):
        raise ValueError(f"terrain must be a bipedenv.terrain.Terrain, got {terrain!r}")
    profile = sample(terrain, grid)
    spec = build_spec(robot, profile, friction)
    if timestep is not None:
        if not 0 < timestep <= 1e-3:
            raise ValueError(f"timestep must be in (0, 0.001] s, got {timestep!r}")
        spec.option.timestep = timestep
    model = spec.compile()
    biped = BipedModel(info=info, model=model, profile=profile, friction=friction)
    # The compiler rescales hfield data to span [0, 1]; write the profile's own data back so the
    # surface is exactly z_offset + elevation * data whatever the terrain's range.
    biped.set_terrain(terrain)
    return biped
