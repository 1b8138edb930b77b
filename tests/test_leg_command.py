"""Each robot's ``leg_command``: which laws run in which gait phase, written once for both the
Python controller and the compiled kernel.

The laws themselves are held to the thesis in tests/test_laws.py; here the phase -> law table of
each robot module's docstring, and the compiled rules against the Python ones bit for bit
(tests/test_trajectory_regression.py holds whole trajectories of both implementations).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from bipedenv.controllers import five_link, seven_link
from bipedenv.controllers.five_link import P5, FiveLinkParams
from bipedenv.controllers.fsm import (
    FIVE_LINK_MODES,
    MODE_STANCE,
    MODE_SWING,
    MODE_TRAILING,
    PH_LIFT_OFF,
    PH_LOADING,
    PH_PUSH_OFF,
    PH_STANCE,
    PH_SWING,
    PH_TRAILING,
    PHASE_ORDER,
)
from bipedenv.controllers.laws import (
    HALF_PI,
    five_link_swing_length,
    ramped_rest_length,
    spring_damper,
    stance_law,
    swing_angle_pd,
)
from bipedenv.controllers.layout import pack
from bipedenv.controllers.seven_link import P7, SevenLinkParams

G = 9.81
DT = 0.002


def _slots7(**kw: Any) -> list[float]:
    return pack(P7, SevenLinkParams(**kw), gravity=G, dt=DT).tolist()


def _slots5(**kw: Any) -> list[float]:
    return pack(P5, FiveLinkParams(**kw), gravity=G).tolist()


# A leg mid-step: (rest, length, length_rate, angle, angle_rate, end_x, end_z, com_x, com_z,
# alpha_d, beta_tilde, q_a, qd_a); angle is the virtual leg's from the ground (pi/2 upright).
LEG7 = (0.55, 0.52, -0.1, 1.7, 0.4, 0.05, 0.0, 0.0, 0.75, 1.75, 0.02, 0.1, -0.3)


def test_seven_link_phases_run_the_documented_laws() -> None:
    p = SevenLinkParams()
    slots = _slots7()
    rest, length, length_rate, angle, angle_rate, end_x, end_z, com_x, com_z, alpha_d, \
        beta_tilde, q_a, qd_a = LEG7
    out = {code: seven_link.leg_command(code, *LEG7, slots) for code in range(len(PHASE_ORDER))}
    # stance phases: the spring and force-direction control (one law), no swing terms
    for code in (PH_LOADING, PH_STANCE, PH_PUSH_OFF):
        target, radial, tangential, beta, _ = out[code]
        assert target == rest
        assert (radial, tangential, beta) == stance_law(
            p.k, p.k_d, rest, length, length_rate, angle, end_x, end_z, com_x, com_z,
            beta_tilde, None, p.beta_margin)
    # ankle: damped at heel strike and foot flat, a PD to q_a^p at push-off and in double
    # support, a PD to q_a^sw in the air
    assert out[PH_LOADING][4] == out[PH_STANCE][4] == pytest.approx(-p.ankle_damping * qd_a)
    push_off = p.k_a * (p.push_off_ankle - q_a) - p.ankle_damping * qd_a
    assert out[PH_PUSH_OFF][4] == out[PH_TRAILING][4] == pytest.approx(push_off)
    swing_ankle = -p.k_a * (q_a - p.swing_ankle) - p.ankle_damping * qd_a
    assert out[PH_SWING][4] == out[PH_LIFT_OFF][4] == pytest.approx(swing_ankle)
    # double support: the unilateral spring alone
    target, radial, tangential, beta, _ = out[PH_TRAILING]
    assert (target, tangential, beta) == (rest, 0.0, 0.0)
    assert radial == spring_damper(p.k, p.k_d, rest, length, length_rate, True) >= 0.0
    # in the air: the retraction profile's length (not the rest length) and the VBLA angle PD
    for code in (PH_SWING, PH_LIFT_OFF):
        target, radial, tangential, beta, _ = out[code]
        assert target < p.rest_length and beta == 0.0
        assert tangential * length == pytest.approx(
            swing_angle_pd(alpha_d, angle, angle_rate, p.c_sw, p.d_sw))
    assert out[PH_SWING] == out[PH_LIFT_OFF]


def test_seven_link_parameters_reach_the_laws_through_their_slots() -> None:
    """A parameter changed in the dataclass changes its law's output (the slot is read)."""
    base = seven_link.leg_command(PH_PUSH_OFF, *LEG7, _slots7())
    assert seven_link.leg_command(PH_PUSH_OFF, *LEG7, _slots7(k=20000.0))[1] > base[1]
    assert seven_link.leg_command(PH_PUSH_OFF, *LEG7, _slots7(push_off_ankle=-0.5))[4] < base[4]
    cone = seven_link.leg_command(PH_STANCE, *LEG7, _slots7(friction=0.05))
    free = seven_link.leg_command(PH_STANCE, *LEG7, _slots7())
    assert cone[3] != free[3]  # a narrow cone clips the force direction beta
    swing = seven_link.leg_command(PH_SWING, *LEG7, _slots7(swing_ankle=0.0))[4]
    assert swing < seven_link.leg_command(PH_SWING, *LEG7, _slots7())[4]


def test_seven_link_stance_rest() -> None:
    assert seven_link.stance_rest(_slots7(), 0.5) == 0.55
    assert seven_link.stance_rest(_slots7(stance_preload=0.06), 0.52) == pytest.approx(0.58)
    assert seven_link.stance_rest(_slots7(stance_preload=0.06), 0.45) == 0.55


# (rest, since_touchdown, length, length_rate, angle, angle_rate, end_x, end_z, com_x, com_z,
#  alpha_d, beta_tilde, contact, extended, scuffed, support_dz)
LEG5 = (0.35, 0.1, 0.34, -0.2, 1.65, 0.5, 0.05, 0.0, 0.0, 0.34, 1.8, 0.03, False, False, False,
        0.34)


def test_five_link_modes_run_the_documented_laws() -> None:
    p = FiveLinkParams()
    slots = _slots5()
    rest, since, length, length_rate, angle, angle_rate, end_x, end_z, com_x, com_z, alpha_d, \
        beta_tilde, contact, extended, scuffed, support_dz = LEG5
    assert FIVE_LINK_MODES[MODE_STANCE] == "stance"
    now = ramped_rest_length(rest, p.rest_length, p.rest_ramp_time, since)
    target, radial, tangential, beta, ext, scuff = five_link.leg_command(MODE_STANCE, *LEG5,
                                                                         slots)
    assert target == now and (ext, scuff) == (extended, scuffed)
    assert (radial, tangential, beta) == pytest.approx(stance_law(
        p.k, p.k_d, now, length, length_rate, angle, end_x, end_z, com_x, com_z, beta_tilde,
        p.friction, p.beta_margin))
    target, radial, tangential, beta, *_ = five_link.leg_command(MODE_TRAILING, *LEG5, slots)
    assert (target, tangential, beta) == (now, 0.0, 0.0)
    assert radial == spring_damper(p.k, p.k_d, now, length, length_rate, True)
    target, radial, tangential, beta, ext, scuff = five_link.leg_command(MODE_SWING, *LEG5, slots)
    assert (target, ext, scuff) == five_link_swing_length(
        angle - HALF_PI, alpha_d, contact, extended, scuffed, support_dz, p.rest_length,
        p.retracted_fraction, p.scuff_fraction, p.extend_angle, p.extend_lead,
        p.touchdown_extended_only, p.swing_clearance)
    # the swing spring is bilateral: it may pull the foot up
    assert radial == spring_damper(p.k, p.k_d, target, length, length_rate, False)
    assert tangential * length == pytest.approx(
        swing_angle_pd(alpha_d, angle, angle_rate, p.c_sw, p.d_sw))
    assert beta == 0.0


@pytest.mark.parametrize("robot", ["five_link", "seven_link"])
def test_step_commands_are_vbla_and_force_direction(robot: str) -> None:
    """Once per step: VBLA's touchdown angle (pi/2 standing still, the foot ahead of the hip
    when walking forward) and the force-direction term beta_tilde = -c (phi - phi_d) - d phidot,
    each with its robot's own parameters."""
    module, slots, p = ((five_link, _slots5(), FiveLinkParams()) if robot == "five_link"
                        else (seven_link, _slots7(), SevenLinkParams()))
    alpha_d, beta_tilde = module.step_commands(0.0, 0.0, p.pitch_ref, 0.0, slots)
    assert alpha_d == pytest.approx(HALF_PI) and beta_tilde == 0.0
    alpha_d, beta_tilde = module.step_commands(0.8, -0.1, p.pitch_ref + 0.1, 0.5, slots)
    assert alpha_d > HALF_PI
    assert beta_tilde == pytest.approx(-p.c * 0.1 - p.d * 0.5)


def test_five_link_rest_rules() -> None:
    slots = _slots5()
    p = FiveLinkParams()
    assert p.rest_length == 0.37
    assert five_link.stance_rest(slots, 0.30) == pytest.approx(0.30 + p.preload_max)
    assert five_link.stance_rest(slots, 0.36) == p.rest_length
    assert five_link.stance_rest(slots, 0.40) == pytest.approx(0.40 + p.preload_min)
    assert five_link.rest_now(slots, 0.33, p.rest_ramp_time + 1.0) == p.rest_length
    assert five_link.rest_now(slots, 0.33, 0.0) == 0.33


def test_compiled_leg_commands_are_the_python_ones_bit_for_bit() -> None:
    """The kernels run these very functions compiled (controllers.kernels registers each robot's
    KERNEL_RULES): every phase and mode, random legs and parameters with and without the
    optional ones, the same bits in both."""
    import bipedenv.controllers.kernels  # noqa: F401  (registers the rules with numba)
    from numba import njit

    @njit
    def seven(code: int, a: np.ndarray, p: np.ndarray) -> tuple:  # type: ignore[type-arg]
        return (seven_link.leg_command(code, a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7],
                                       a[8], a[9], a[10], a[11], a[12], p),
                seven_link.stance_rest(p, a[1]),
                seven_link.step_commands(a[2], a[4], a[10], a[12], p))

    @njit
    def five(code: int, a: np.ndarray, flags: np.ndarray, p: np.ndarray) -> tuple:  # type: ignore[type-arg]
        return (five_link.leg_command(code, a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7],
                                      a[8], a[9], a[10], a[11], flags[0], flags[1], flags[2],
                                      a[12], p),
                five_link.stance_rest(p, a[2]), five_link.rest_now(p, a[0], a[1]),
                five_link.step_commands(a[3], a[5], a[11], a[1], p))

    rng = np.random.default_rng(3)
    lo7 = np.array([0.5, 0.4, -1, 1.2, -2, -0.2, -0.05, -0.1, 0.6, 1.2, -0.5, -0.6, -3])
    hi7 = np.array([0.6, 0.6, 1, 2.0, 2, 0.2, 0.05, 0.1, 0.9, 2.0, 0.5, 0.6, 3])
    lo5 = np.array([0.3, 0.0, 0.28, -1, 1.2, -2, -0.2, -0.05, -0.1, 0.28, 1.3, -0.3, 0.28])
    hi5 = np.array([0.4, 1.0, 0.4, 1, 2.0, 2, 0.2, 0.05, 0.1, 0.4, 2.0, 0.3, 0.4])
    for i in range(200):
        extra7 = {"friction": 0.6, "stance_preload": 0.03} if i % 2 else {}
        p7 = pack(P7, SevenLinkParams(k=float(rng.uniform(1e4, 2e4)), **extra7), gravity=G,
                  dt=DT)
        a7 = rng.uniform(lo7, hi7)
        for code in range(len(PHASE_ORDER)):
            x = a7.tolist()
            py = (seven_link.leg_command(code, *x, p7.tolist()),
                  seven_link.stance_rest(p7.tolist(), x[1]),
                  seven_link.step_commands(x[2], x[4], x[10], x[12], p7.tolist()))
            assert repr(seven(code, a7, p7)) == repr(py)
        p5 = pack(P5, FiveLinkParams(friction=None if i % 2 else 0.5,
                                     touchdown_extended_only=bool(i % 3)), gravity=G)
        a5 = rng.uniform(lo5, hi5)
        flags = rng.uniform(size=3) < 0.5
        for code in range(len(FIVE_LINK_MODES)):
            args = a5.tolist()
            py5 = (five_link.leg_command(code, *args[:12], *(bool(f) for f in flags), args[12],
                                         p5.tolist()),
                   five_link.stance_rest(p5.tolist(), args[2]),
                   five_link.rest_now(p5.tolist(), args[0], args[1]),
                   five_link.step_commands(args[3], args[5], args[11], args[1], p5.tolist()))
            assert repr(five(code, a5, flags, p5)) == repr(py5)
    assert not math.isnan(seven(PH_SWING, a7, p7)[0][0])


# The per-phase laws: called from the robots' leg_command / step_commands only, so a change of
# what a phase does is one edit that both implementations run.
PHASE_LAWS = ("stance_law", "ankle_damped", "ankle_push_off", "ankle_swing", "swing_angle_pd",
              "seven_link_swing_length", "five_link_swing_length", "spring_damper_tracking",
              "vbla_touchdown_angle", "force_direction", "ramped_rest_length",
              "five_link_stance_rest", "preloaded_rest_length")


def _law_calls(path: str) -> dict[str, set[str]]:
    """The PHASE_LAWS each top-level function (or method, as Class.method) of a file calls."""
    import ast

    tree = ast.parse(open(path, encoding="utf-8").read())
    out: dict[str, set[str]] = {}

    def visit(node: ast.AST, name: str) -> None:
        calls = {n.func.id for n in ast.walk(node)
                 if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                 and n.func.id in PHASE_LAWS}
        if calls:
            out[name] = calls

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            visit(node, node.name)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    visit(item, f"{node.name}.{item.name}")
    return out


def test_phase_laws_are_called_in_one_place_per_robot() -> None:
    from bipedenv.controllers import kernels

    assert _law_calls(kernels.__file__) == {}
    assert set(_law_calls(seven_link.__file__)) == {"stance_rest", "step_commands",
                                                    "leg_command"}
    assert set(_law_calls(five_link.__file__)) == {"stance_rest", "rest_now", "step_commands",
                                                   "leg_command"}
    for module in (five_link, seven_link):
        assert {f.__name__ for f in module.KERNEL_RULES} == set(_law_calls(module.__file__))
