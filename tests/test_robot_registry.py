"""bipedenv.robots is the one source of what a robot is: every module that answers a per-robot
question (models, the controller front, the env's leg modes, the thesis terrain) answers the
registry's answer, and the registry's strings name things that exist."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import subprocess
import sys
from pathlib import Path

import bipedenv.controllers.reference as controller_front
import pytest
from bipedenv.controllers.fsm import FIVE_LINK_MODES, Phase
from bipedenv.controllers.reference import ReferenceController, default_params

import bipedenv.envs.reference as env_reference
import bipedenv.models as models
import bipedenv.robots as robots
import bipedenv.terrain as terrain

ROOT = Path(__file__).resolve().parents[1]


def test_models_re_export_the_registry() -> None:
    assert models.ROBOTS == robots.ROBOTS
    assert models.RobotInfo is robots.Robot
    for robot in robots.ROBOTS:
        assert models.robot_info(robot) is robots.robot_info(robot)
        assert robots.robot_info(robot).name == robot


def test_robot_orders_users_see_are_unchanged() -> None:
    # models.ROBOTS (bench grid, demo figures, CLI defaults): the registry's order, 7-link first;
    # controllers.reference.ROBOTS (fast_bench, benchmark_reference --robot): alphabetical.
    assert robots.ROBOTS == ("seven_link", "five_link")
    assert controller_front.ROBOTS == ("five_link", "seven_link")
    assert set(controller_front.ROBOTS) == set(robots.ROBOTS)


@pytest.mark.parametrize("robot", robots.ROBOTS)
def test_per_robot_answers_are_the_registry_entry(robot: str) -> None:
    entry = robots.robot_info(robot)
    assert env_reference.PHASES[robot] == entry.leg_modes
    assert env_reference.phase_names(robot) == entry.leg_modes
    assert terrain.thesis_terrain(robot).amplitude == entry.thesis_amplitude
    assert type(default_params(robot)).__name__ == entry.params_class
    biped = models.build_model(robot)
    assert biped.info is entry
    for implementation, name in (("python", entry.controller_class),
                                 ("fast", entry.fast_class)):
        front = ReferenceController(biped.model, robot, implementation=implementation)
        assert type(front.impl).__name__ == name
    assert set(env_reference.PHASES) == set(robots.ROBOTS)


def test_thesis_amplitudes_are_the_thesis_values() -> None:
    # thesis patch: A = 5 cm for the 5-link, 4 cm for the 7-link
    assert robots.robot_info("five_link").thesis_amplitude == 0.05
    assert robots.robot_info("seven_link").thesis_amplitude == 0.04


def test_leg_modes_are_the_controllers_mode_strings() -> None:
    seven = robots.robot_info("seven_link").leg_modes
    assert seven == tuple(p.value for p in (Phase.SWING, Phase.LOADING, Phase.STANCE,
                                            Phase.PUSH_OFF, Phase.TRAILING, Phase.LIFT_OFF))
    assert sorted(seven) == sorted(p.value for p in Phase)  # every phase, once
    assert robots.robot_info("five_link").leg_modes == FIVE_LINK_MODES


@pytest.mark.parametrize("robot", robots.ROBOTS)
def test_registry_names_resolve(robot: str) -> None:
    entry = robots.robot_info(robot)
    module = importlib.import_module(f"bipedenv.controllers.{entry.controller_module}")
    assert isinstance(getattr(module, entry.controller_class), type)
    assert dataclasses.is_dataclass(getattr(module, entry.params_class))
    assert callable(module.set_initial_state)
    fast = importlib.import_module("bipedenv.controllers.fast_controllers")
    assert isinstance(getattr(fast, entry.fast_class), type)
    assert "<mujoco" in models.mjcf_text(entry.mjcf)
    model = models.build_model(robot).model
    for name in entry.actuated_joints + entry.root_joints:
        model.joint(name)  # KeyError if the MJCF lacks it
    for name in entry.foot_geoms:
        model.geom(name)
    for name in [entry.leg_end(s) for s in entry.sides] + [entry.hip_site]:
        model.site(name)
    model.body(entry.trunk)


@pytest.mark.parametrize("ask", [
    robots.robot_info, models.robot_info, terrain.thesis_terrain, env_reference.phase_names,
    default_params, lambda r: models.build_model(r),
], ids=["robots", "models", "thesis_terrain", "phase_names", "default_params", "build_model"])
def test_unknown_robot_error_names_value_and_choices(ask) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="unknown robot 'three_link'") as err:
        ask("three_link")
    for robot in robots.ROBOTS:
        assert repr(robot) in str(err.value)
    with pytest.raises(ValueError, match="unknown robot"):
        ask(["seven_link"])  # unhashable: the same error, not a TypeError


def test_unknown_robot_in_controller_front_errors() -> None:
    model = models.build_model("five_link").model
    with pytest.raises(ValueError, match=r"unknown robot 'three_link'.*five_link"):
        ReferenceController(model, "three_link")


def _imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
    return names


def test_registry_is_pure_data_and_layers_hold() -> None:
    """robots.py imports the stdlib only (so controllers and terrain may read it); terrain stays
    below models; controllers import neither gymnasium, the envs nor the models."""
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('robots_alone', {robots.__file__!r})\n"
        "mod = importlib.util.module_from_spec(spec)\n"
        "sys.modules['robots_alone'] = mod\n"
        "spec.loader.exec_module(mod)\n"
        "assert mod.ROBOTS\n"
        "bad = {'numpy', 'mujoco', 'gymnasium', 'bipedenv'} & set(sys.modules)\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert not any(m.startswith("bipedenv.models")
                   for m in _imported_modules(ROOT / "bipedenv" / "terrain.py"))
    for path in sorted((ROOT / "controllers").glob("*.py")):
        for name in _imported_modules(path):
            assert not name.startswith(("gymnasium", "bipedenv.envs", "bipedenv.models")), (
                f"{path.name} imports {name}")


def test_every_robot_has_a_compiled_kernel_and_loop_code() -> None:
    from bipedenv.controllers.kernels import KERNEL_CODES

    from bipedenv.steploop import ROBOT_CODES

    assert set(KERNEL_CODES) == set(robots.ROBOTS)
    assert ROBOT_CODES is KERNEL_CODES
    assert 0 not in KERNEL_CODES.values()  # 0 is the loop's "no controller"
    assert len(set(KERNEL_CODES.values())) == len(KERNEL_CODES)
