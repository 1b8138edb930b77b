"""The robot registry: everything the package knows about a robot, as one entry of :data:`ROBOTS`.

Pure data (stdlib only): the controllers library, the terrain module and the models all read it
without importing each other, so it sits below them all. A new robot is its MJCF file, its
controller module (and its kernel and fast class) and one :class:`Robot` entry here; the models
(naming, MJCF), the controller front (``controllers.reference``), the env's leg modes
(``envs.reference.PHASES``) and the thesis terrain (``terrain.thesis_terrain``) read it from here.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ROBOTS", "Robot", "robot_info"]


@dataclass(frozen=True)
class Robot:
    """One robot: the names a controller or env looks up on it, and where its pieces live."""

    name: str
    sides: tuple[str, str]
    leg_joints: tuple[str, ...]  # per side, proximal to distal: hip, knee(, ankle)
    leg_end_site: str  # virtual leg end: the foot (5-link) or the ankle (7-link), per side
    contact_points: tuple[str, ...]  # foot contact geoms per side: ("foot",) or ("heel", "toe")
    mjcf: str  # file name in bipedenv.assets.mjcf (assets/mjcf/ in the repo)
    thesis_amplitude: float  # m: amplitude of the thesis's sine patch for this robot
    # The controller's leg modes in gait-cycle order: the strings of leg_modes() and the one-hot
    # order of the env's phase observations.
    leg_modes: tuple[str, ...]
    controller_module: str  # module inside bipedenv.controllers
    controller_class: str  # the Python controller class in that module
    params_class: str  # its parameter dataclass in that module
    fast_class: str  # the numba-backed controller class in bipedenv.controllers.fast_controllers
    root_joints: tuple[str, str, str] = ("rootx", "rootz", "rooty")
    trunk: str = "trunk"
    hip_site: str = "hip"

    def joint(self, side: str, part: str) -> str:
        return f"{side}_{part}"

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        return tuple(f"{s}_{j}" for s in self.sides for j in self.leg_joints)

    @property
    def foot_geoms(self) -> tuple[str, ...]:
        return tuple(f"{s}_{p}" for s in self.sides for p in self.contact_points)

    def leg_end(self, side: str) -> str:
        return f"{side}_{self.leg_end_site}"


# Registry order is the order robots are listed in (bench grid, demo figures, CLI defaults):
# the 7-link, the env's default robot, first.
_REGISTRY: tuple[Robot, ...] = (
    Robot(
        name="seven_link",
        sides=("left", "right"),
        leg_joints=("hip", "knee", "ankle"),
        leg_end_site="ankle",
        contact_points=("heel", "toe"),
        mjcf="seven_link.xml",
        thesis_amplitude=0.04,
        # controllers.fsm.Phase SWING, LOADING, STANCE, PUSH_OFF, TRAILING, LIFT_OFF (tested)
        leg_modes=("swing", "loading", "stance", "push_off", "trailing", "lift_off"),
        controller_module="seven_link",
        controller_class="SevenLinkController",
        params_class="SevenLinkParams",
        fast_class="FastSevenLinkController",
    ),
    Robot(
        name="five_link",
        sides=("left", "right"),
        leg_joints=("hip", "knee"),
        leg_end_site="foot",
        contact_points=("foot",),
        mjcf="five_link.xml",
        thesis_amplitude=0.05,
        leg_modes=("swing", "stance", "trailing"),  # controllers.fsm.FIVE_LINK_MODES (tested)
        controller_module="five_link",
        controller_class="FiveLinkController",
        params_class="FiveLinkParams",
        fast_class="FastFiveLinkController",
    ),
)
_BY_NAME: dict[str, Robot] = {r.name: r for r in _REGISTRY}
ROBOTS: tuple[str, ...] = tuple(_BY_NAME)


def robot_info(robot: str) -> Robot:
    """The registry entry of ``robot`` (one of :data:`ROBOTS`)."""
    entry = _BY_NAME.get(robot) if isinstance(robot, str) else None
    if entry is None:
        raise ValueError(f"unknown robot {robot!r}; valid choices: {list(ROBOTS)}")
    return entry
