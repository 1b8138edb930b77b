"""The kernels' parameter layout comes from the parameter dataclasses (controllers.layout)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

import numpy as np
import pytest
from bipedenv.controllers import kernels as K
from bipedenv.controllers.fast_controllers import COMMAND_FIELDS, COMMANDS
from bipedenv.controllers.five_link import FiveLinkParams
from bipedenv.controllers.layout import kernel_layout, pack
from bipedenv.controllers.seven_link import SevenLinkParams


@dataclass(frozen=True)
class _Inner:
    gain: float = 2.0
    flag: bool = True


@dataclass(frozen=True)
class _Params:
    a: float = 1.5
    steps: int = 3
    limit: float | None = None
    inner: _Inner = field(default_factory=_Inner)


def test_rules_per_field_kind() -> None:
    layout = kernel_layout("L", _Params, extras=("gravity",))
    assert list(layout._fields) == ["a", "has_limit", "limit", "gain", "flag", "gravity"]
    assert list(layout) == list(range(6)) and layout.gain == 3
    p = pack(layout, _Params(limit=0.25, inner=_Inner(gain=-4.0, flag=False)), gravity=9.81)
    np.testing.assert_array_equal(p, [1.5, 1.0, 0.25, -4.0, 0.0, 9.81])
    p = pack(layout, _Params(), gravity=1.0)
    assert p[layout.has_limit] == 0.0 and p[layout.limit] == 0.0 and p[layout.flag] == 1.0


def test_errors_name_the_problem() -> None:
    layout = kernel_layout("L", _Params, extras=("gravity",))
    with pytest.raises(ValueError, match="needs the extra 'gravity'"):
        pack(layout, _Params())
    with pytest.raises(ValueError, match=r"no extra\(s\) \['dt'\]"):
        pack(layout, _Params(), gravity=1.0, dt=0.001)
    with pytest.raises(TypeError, match="expected _Params, got _Inner"):
        pack(layout, _Inner(), gravity=1.0)
    with pytest.raises(ValueError, match="'gain' appears twice"):
        kernel_layout("L", _Params, extras=("gain",))

    @dataclass
    class Bad:
        name: str = "x"

    with pytest.raises(TypeError, match=r"Bad\.name: a kernel parameter must be"):
        kernel_layout("B", Bad)


def _float_fields(cls: type) -> set[str]:
    out: set[str] = set()
    for f in fields(cls):
        if dataclasses.is_dataclass(f.default_factory if f.default_factory is not
                                    dataclasses.MISSING else None):
            out |= _float_fields(f.default_factory)  # type: ignore[arg-type]
        elif f.type in ("float", "bool", "float | None"):
            out.add(f.name)
    return out


@pytest.mark.parametrize(("layout", "cls"), [(K.P5, FiveLinkParams), (K.P7, SevenLinkParams)])
def test_robot_layouts_hold_every_float_parameter(layout: type, cls: type) -> None:
    names = set(layout._fields)
    assert _float_fields(cls) <= names
    assert "gravity" in names


def test_packed_values_are_the_instance_values() -> None:
    p5 = FiveLinkParams(k=7000.0, friction=None, pitch_ref=-0.05)
    arr = pack(K.P5, p5, gravity=9.81)
    assert arr[K.P5.k] == 7000.0 and arr[K.P5.pitch_ref] == -0.05
    assert arr[K.P5.has_friction] == 0.0 and arr[K.P5.gravity] == 9.81
    p7 = SevenLinkParams(stance_preload=0.01)
    arr = pack(K.P7, p7, gravity=9.81, dt=0.002)
    assert arr[K.P7.has_stance_preload] == 1.0 and arr[K.P7.stance_preload] == 0.01
    assert arr[K.P7.min_swing_time] == p7.fsm.min_swing_time and arr[K.P7.dt] == 0.002


def test_commands_name_fields_both_robots_share() -> None:
    assert tuple(COMMAND_FIELDS) == COMMANDS
    for layout in (K.P5, K.P7):
        assert set(COMMAND_FIELDS.values()) <= set(layout._fields)
