"""The 7-link FSM (controllers/fsm.py) on scripted foot-condition sequences, without MuJoCo."""

from __future__ import annotations

import subprocess
import sys

import pytest
from bipedenv.controllers.fsm import (
    FOOT_ORDER,
    PH_LIFT_OFF,
    PH_LOADING,
    PH_PUSH_OFF,
    PH_STANCE,
    PH_SWING,
    PH_TRAILING,
    PHASE_ORDER,
    Debounce,
    FootCondition,
    FSMParams,
    GaitFSM,
    LegFSM,
    Phase,
    advance,
    ankle_ahead,
    debounce,
    five_link_touchdown,
    five_link_trailing_ends,
    foot_code,
    foot_condition,
    thesis_state,
)

DT = 0.001
PARAMS = FSMParams()


def run_leg(leg: LegFSM, heel: bool, toe: bool, steps: int, *, ahead: bool = True,
            past_toe: bool = False, force: float = 100.0,
            other_struck: bool = False) -> list[Phase]:
    phases = []
    for _ in range(steps):
        leg.sense(heel, toe)
        phases.append(leg.advance(leg.touchdown_ready(ahead), other_struck, past_toe, force))
    return phases


def test_fsm_module_loads_without_mujoco_or_numpy() -> None:
    """Loaded from its file alone (not through the bipedenv package, which imports MuJoCo), the
    FSM pulls in neither mujoco nor numpy."""
    import bipedenv.controllers.fsm as fsm

    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('fsm_alone', {fsm.__file__!r})\n"
        "mod = importlib.util.module_from_spec(spec)\n"
        "sys.modules['fsm_alone'] = mod\n"
        "spec.loader.exec_module(mod)\n"
        "assert mod.GaitFSM and 'mujoco' not in sys.modules and 'numpy' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize(("heel", "toe", "expected"), [
    (True, False, FootCondition.HEEL_STRIKE),
    (True, True, FootCondition.FOOT_FLAT),
    (False, True, FootCondition.HEEL_OFF),
    (False, False, FootCondition.TOE_OFF),
])
def test_foot_conditions(heel: bool, toe: bool, expected: FootCondition) -> None:
    assert foot_condition(heel, toe) is expected


def test_debounce_needs_consecutive_disagreement() -> None:
    d = Debounce(on_steps=2, off_steps=3)
    assert [d.update(x) for x in (True, False, True, True)] == [False, False, False, True]
    # two False then True: the counter restarts, the value holds
    assert [d.update(x) for x in (False, False, True, False, False, False)] == [
        True, True, True, True, True, False]


def test_heel_strike_foot_flat_heel_off_toe_off_cycle() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.SWING)
    on = round(PARAMS.contact_on_time / DT)
    # heel strike: LOADING after the debounce
    phases = run_leg(leg, heel=True, toe=False, steps=on)
    assert phases[-1] is Phase.LOADING and phases[-2] is Phase.SWING
    assert leg.foot is FootCondition.HEEL_STRIKE and leg.struck
    # foot flat: STANCE
    phases = run_leg(leg, heel=True, toe=True, steps=on)
    assert leg.foot is FootCondition.FOOT_FLAT and phases[-1] is Phase.STANCE
    # CoM passes the toe: push-off, kept through heel-off
    assert run_leg(leg, True, True, 1, past_toe=True)[-1] is Phase.PUSH_OFF
    run_leg(leg, heel=False, toe=True, steps=20, past_toe=True)
    assert leg.foot is FootCondition.HEEL_OFF and leg.phase is Phase.PUSH_OFF
    # the other heel strikes: double support
    assert run_leg(leg, False, True, 1, other_struck=True)[-1] is Phase.TRAILING
    # toe-off (after the off-debounce) ends it
    off = round(PARAMS.contact_off_time / DT)
    phases = run_leg(leg, heel=False, toe=False, steps=off)
    assert phases[-1] is Phase.SWING and phases[-2] is Phase.TRAILING
    assert leg.foot is FootCondition.TOE_OFF


def test_chattering_contacts_are_debounced() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.SWING)
    # 1 ms on / 1 ms off chatter never reaches the 2 ms on-debounce: no touchdown
    for i in range(200):
        run_leg(leg, heel=i % 2 == 0, toe=False, steps=1)
    assert leg.phase is Phase.SWING
    # a flat foot whose heel chatters stays in stance and keeps its foot-flat condition
    leg.reset(Phase.STANCE)
    for i in range(200):
        run_leg(leg, heel=i % 3 != 0, toe=True, steps=1)
    assert leg.phase is Phase.STANCE and leg.foot is FootCondition.FOOT_FLAT


def test_touchdown_needs_ankle_ahead_and_min_swing_time() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.PUSH_OFF)
    run_leg(leg, False, True, 1, other_struck=True)
    run_leg(leg, False, False, 50)
    assert leg.phase is Phase.SWING
    # toe scuff behind the hip: not a step
    run_leg(leg, False, True, 20, ahead=False)
    assert leg.phase is Phase.SWING
    # ahead of the hip but too soon after lift-off
    leg2 = LegFSM(DT)
    leg2.reset(Phase.TRAILING)
    run_leg(leg2, False, False, 20)
    assert leg2.phase is Phase.SWING
    run_leg(leg2, True, False, 20)
    assert leg2.phase is Phase.SWING
    run_leg(leg2, True, False, round(PARAMS.min_swing_time / DT))
    assert leg2.phase is Phase.LOADING


def test_trailing_ends_on_zero_force_or_timeout() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.TRAILING)
    assert run_leg(leg, True, True, 5, force=50.0)[-1] is Phase.TRAILING
    # spring unloaded, foot still down: swing mode with the toe on the ground (thesis S1)
    assert run_leg(leg, True, True, 1, force=0.0)[-1] is Phase.LIFT_OFF
    # the toe leaves: SWING
    off = round(PARAMS.contact_off_time / DT)
    assert run_leg(leg, False, False, off)[-1] is Phase.SWING
    leg.reset(Phase.TRAILING)
    phases = run_leg(leg, True, True, round(PARAMS.max_trailing_time / DT), force=80.0)
    assert phases[-2] is Phase.TRAILING and phases[-1] is Phase.LIFT_OFF
    # a toe that drags stops blocking the swing after max_lift_off_time
    phases = run_leg(leg, False, True, round(PARAMS.max_lift_off_time / DT))
    assert phases[-1] is Phase.SWING


def test_loading_times_out_on_a_crest() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.LOADING, heel=False, toe=True)
    phases = run_leg(leg, False, True, round(PARAMS.loading_timeout / DT))
    assert phases[-1] is Phase.STANCE


def test_push_off_trigger_only_from_stance() -> None:
    leg = LegFSM(DT)
    leg.reset(Phase.STANCE)
    assert run_leg(leg, True, True, 10, past_toe=False)[-1] is Phase.STANCE
    assert run_leg(leg, True, True, 1, past_toe=True)[-1] is Phase.PUSH_OFF
    # the CoM moving back behind the toe does not cancel push-off
    assert run_leg(leg, True, True, 10, past_toe=False)[-1] is Phase.PUSH_OFF
    leg.reset(Phase.SWING)
    assert run_leg(leg, False, False, 10, past_toe=True)[-1] is Phase.SWING


def test_gait_fsm_full_step_and_thesis_states() -> None:
    g = GaitFSM(DT)
    g.reset(stance_leg=0)
    assert g.phases == (Phase.STANCE, Phase.SWING)
    assert g.stance_leg == 0 and g.thesis_state == 2
    down, up = True, False

    def step(n: int, c0: tuple[bool, bool], c1: tuple[bool, bool], past0: bool = False,
             ahead1: bool = True, f0: float = 100.0) -> None:
        for _ in range(n):
            g.update((c0[0], c1[0]), (c0[1], c1[1]), (False, ahead1), (past0, False),
                     (f0, 100.0))

    step(50, (down, down), (up, up))
    step(1, (down, down), (up, up), past0=True)
    assert g.phases == (Phase.PUSH_OFF, Phase.SWING) and g.thesis_state == 3
    # leg 1 heel strikes: leg 1 LOADING, leg 0 TRAILING (thesis S4), stance hands over
    step(2, (up, down), (down, up))
    assert g.phases == (Phase.TRAILING, Phase.LOADING)
    assert g.thesis_state == 4 and g.stance_leg == 1 and g.touchdowns == 1
    # leg 0's spring unloads: swing mode with its toe down (S1 with leg 0 as leg 1)
    step(2, (up, down), (down, down), f0=0.0)
    assert g.phases == (Phase.LIFT_OFF, Phase.STANCE) and g.thesis_state == 1
    step(20, (up, up), (down, down))
    assert g.phases == (Phase.SWING, Phase.STANCE) and g.thesis_state == 2


def test_thesis_state_outside_cycle_is_zero() -> None:
    assert thesis_state(Phase.SWING, Phase.SWING) == 0
    assert thesis_state(Phase.STANCE, Phase.STANCE) == 0


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_dt_raises(bad: float) -> None:
    with pytest.raises(ValueError, match="dt"):
        LegFSM(bad)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="min_swing_time"):
        FSMParams(min_swing_time=-0.1)
    with pytest.raises(ValueError, match="stance_leg"):
        GaitFSM(DT).reset(2)
    with pytest.raises(ValueError, match="phase"):
        LegFSM(DT).reset("stance")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="on_steps"):
        Debounce(0, 1)


def test_codes_follow_the_enums() -> None:
    assert PHASE_ORDER[PH_SWING] is Phase.SWING and PHASE_ORDER[PH_TRAILING] is Phase.TRAILING
    assert set(PHASE_ORDER) == set(Phase) and set(FOOT_ORDER) == set(FootCondition)
    for heel in (False, True):
        for toe in (False, True):
            assert FOOT_ORDER[foot_code(heel, toe)] is foot_condition(heel, toe)


def test_rules_on_codes() -> None:
    """The transition rule the Python FSM and the kernels share, case by case."""
    flat, toe_off = foot_code(True, True), foot_code(False, False)
    kw = {"dt": DT, "loading_timeout": 0.15, "max_trailing_time": 0.25, "max_lift_off_time": 0.1}

    def step(phase: int, foot: int, struck: bool = False, other: bool = False,
             past: bool = False, force: float = 50.0, t: float = 0.0) -> tuple[int, float, float]:
        return advance(phase, foot, t, 1.0, struck, other, past, force, **kw)

    assert step(PH_SWING, flat, struck=True) == (PH_LOADING, 0.0, 1.0 + DT)
    assert step(PH_LOADING, flat)[0] == PH_STANCE
    assert step(PH_LOADING, flat, past=True)[0] == PH_PUSH_OFF
    assert step(PH_LOADING, foot_code(True, False), t=0.2)[0] == PH_STANCE  # timeout
    assert step(PH_STANCE, flat, other=True)[0] == PH_TRAILING
    assert step(PH_TRAILING, toe_off) == (PH_SWING, 0.0, 0.0)
    assert step(PH_TRAILING, flat, force=0.0) == (PH_LIFT_OFF, 0.0, 0.0)
    assert step(PH_LIFT_OFF, flat, t=0.1)[0] == PH_SWING
    assert step(PH_STANCE, flat, t=0.5) == (PH_STANCE, 0.5 + DT, 1.0 + DT)  # stays
    assert [debounce(False, c, True, 2, 3) for c in (0, 1)] == [(False, 1), (True, 0)]
    assert debounce(True, 2, False, 2, 3) == (False, 0)
    assert debounce(True, 2, True, 2, 3) == (True, 0)
    # 5-link: touchdown of an extended swing leg ahead of the hip; end of double support
    assert five_link_touchdown(True, True, 0.2, 0.1, True, True, True)
    assert not five_link_touchdown(True, True, 0.2, 0.1, True, False, True)
    assert five_link_touchdown(True, True, 0.2, 0.1, True, False, False)
    assert not five_link_touchdown(True, True, 0.05, 0.1, True, True, True)
    assert five_link_trailing_ends(-1.0, True, 0.0, 0.25)
    assert five_link_trailing_ends(10.0, False, 0.0, 0.25)
    assert five_link_trailing_ends(10.0, True, 0.3, 0.25)
    assert not five_link_trailing_ends(10.0, True, 0.1, 0.25)


def test_ankle_ahead_follows_the_direction_of_travel_only_with_backward_steps() -> None:
    # default: ahead means +x, whatever the velocity
    assert ankle_ahead(0.1, 0.0, 0.5, False) and ankle_ahead(0.1, 0.0, -0.5, False)
    assert not ankle_ahead(-0.1, 0.0, -0.5, False)
    # backward steps: behind the hip counts while the robot moves backwards, and only then
    assert ankle_ahead(-0.1, 0.0, -0.5, True) and not ankle_ahead(0.1, 0.0, -0.5, True)
    assert ankle_ahead(0.1, 0.0, 0.5, True) and not ankle_ahead(-0.1, 0.0, 0.5, True)
    assert ankle_ahead(0.1, 0.0, 0.0, True)  # standing still: the default rule
