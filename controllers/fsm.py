"""Per-leg finite state machine of the 7-link walker (thesis chapter 4, Fig. "gait phases").

Pure Python: no MuJoCo, no numpy. The controller feeds it, once per physics step, each leg's raw
heel and toe contacts and three scalar facts (is the ankle ahead of the hip, has the CoM passed
this foot's toe, the leg's spring force); the FSM answers which control mode each leg is in.

The rules are written once, as scalar functions on small-int phase codes (:func:`debounce`,
:func:`foot_code`, :func:`touchdown_ready`, :func:`advance`, :func:`reset_state`; the order of
:data:`PHASE_ORDER` / :data:`FOOT_ORDER`): :class:`LegFSM` / :class:`GaitFSM` wrap them for the
Python controller, and :mod:`controllers.kernels` compiles the same functions with numba into
the fast one. The 5-link's leg modes (swing, stance, trailing) have their rules here too
(:func:`five_link_touchdown`, :func:`five_link_trailing_ends`).

Foot conditions (thesis): from the heel and toe contacts,

=============  ====  ====
condition      heel  toe
=============  ====  ====
heel-strike    down  up
foot-flat      down  down
heel-off       up    down
toe-off        up    up
=============  ====  ====

Heel and toe contacts chatter at 1 ms on rough ground (SPEC §6), so each contact is debounced:
it changes only after the raw value has disagreed for ``contact_on_time`` (making contact) or
``contact_off_time`` (breaking it).

Leg phases (one leg's full cycle)::

    SWING -(contact, ankle ahead of hip, >= min_swing_time)-> LOADING
    LOADING -(foot-flat, or loading_timeout)-> STANCE
    STANCE -(CoM past this foot's toe)-> PUSH_OFF
    LOADING/STANCE/PUSH_OFF -(the other leg touched down)-> TRAILING
    TRAILING -(toe-off)-> SWING
    TRAILING -(spring force <= 0, or max_trailing_time)-> LIFT_OFF (foot still down) or SWING
    LIFT_OFF -(toe-off, or max_lift_off_time)-> SWING

``TRAILING`` is the BTSLIP's double support (SPEC §5/§6): the thesis switches the old stance leg
to swing the instant the other heel strikes, which throws away the energy still in its spring.
Thesis states S1-S4 (named after the phase of the swinging "leg 1") map onto the pair of
phases as :func:`thesis_state` says: S1 pre-swing = leg 1 in LIFT_OFF; S2 initial swing = leg 1
in SWING, leg 2 in LOADING/STANCE; S3 mid-swing = leg 1 in SWING, leg 2 in PUSH_OFF; S4 terminal
swing = leg 1 in LOADING (heel strike, ankle damped until foot-flat), leg 2 in TRAILING.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

__all__ = [
    "FIVE_LINK_MODES",
    "FOOT_ORDER",
    "PHASE_ORDER",
    "STANCE_PHASES",
    "SWING_PHASES",
    "Debounce",
    "FSMParams",
    "FootCondition",
    "GaitFSM",
    "LegFSM",
    "Phase",
    "advance",
    "ankle_ahead",
    "debounce",
    "five_link_touchdown",
    "five_link_trailing_ends",
    "foot_code",
    "foot_condition",
    "pair_thesis_state",
    "reset_state",
    "stance_leg",
    "thesis_state",
    "touchdown_ready",
]


class FootCondition(StrEnum):
    """Foot condition from heel and toe contacts (thesis §4.3.1)."""

    HEEL_STRIKE = "heel_strike"
    FOOT_FLAT = "foot_flat"
    HEEL_OFF = "heel_off"
    TOE_OFF = "toe_off"


# The conditions as small ints (the compiled FSM's codes): FOOT_ORDER[code].
FC_HEEL_STRIKE, FC_FOOT_FLAT, FC_HEEL_OFF, FC_TOE_OFF = range(4)
FOOT_ORDER: tuple[FootCondition, ...] = (FootCondition.HEEL_STRIKE, FootCondition.FOOT_FLAT,
                                         FootCondition.HEEL_OFF, FootCondition.TOE_OFF)


def foot_code(heel: bool, toe: bool) -> int:
    """The thesis's foot condition (table above) for heel and toe contact flags, as its code."""
    if heel:
        return FC_FOOT_FLAT if toe else FC_HEEL_STRIKE
    return FC_HEEL_OFF if toe else FC_TOE_OFF


def foot_condition(heel: bool, toe: bool) -> FootCondition:
    """The thesis's foot condition for heel and toe contact flags."""
    return FOOT_ORDER[foot_code(heel, toe)]


class Phase(StrEnum):
    """Control mode of one leg."""

    SWING = "swing"  # foot clear: swing law, ankle held at q_a^sw
    LIFT_OFF = "lift_off"  # swing law, foot still touching (thesis S1, pre-swing)
    LOADING = "loading"  # heel strike until foot-flat: stance law, ankle damped (thesis S4)
    STANCE = "stance"  # foot flat: stance law
    PUSH_OFF = "push_off"  # stance law + ankle push-off (CoM past the toe)
    TRAILING = "trailing"  # double support: spring only + push-off until the leg unloads


SWING_PHASES: frozenset[Phase] = frozenset({Phase.SWING, Phase.LIFT_OFF})
STANCE_PHASES: frozenset[Phase] = frozenset({Phase.LOADING, Phase.STANCE, Phase.PUSH_OFF})
# The phases as small ints (the compiled FSM's codes): PHASE_ORDER[code].
PH_SWING, PH_LIFT_OFF, PH_LOADING, PH_STANCE, PH_PUSH_OFF, PH_TRAILING = range(6)
PHASE_ORDER: tuple[Phase, ...] = (Phase.SWING, Phase.LIFT_OFF, Phase.LOADING, Phase.STANCE,
                                  Phase.PUSH_OFF, Phase.TRAILING)
_PHASE_CODE: dict[Phase, int] = {p: i for i, p in enumerate(PHASE_ORDER)}


# --- the rules (scalar functions on codes; numba compiles them for the fast controller) -----
def debounce(value: bool, count: int, raw: bool, on_steps: int,
             off_steps: int) -> tuple[bool, int]:
    """One update of a debounced contact: ``value`` follows ``raw`` only after ``on_steps``
    (rising) / ``off_steps`` (falling) updates in a row that disagree with it; ``count`` is
    that run so far. Returns the new ``(value, count)``."""
    if raw == value:
        return value, 0
    count += 1
    if count >= (off_steps if value else on_steps):
        return raw, 0
    return value, count


def reset_state(phase: int, min_swing_time: float) -> tuple[bool, float]:
    """A leg (re)started in ``phase``: whether its foot is down (flat in a stance phase, clear
    in swing) and its time since it left stance (a leg starting in swing may land at once: it
    is placed mid-stride by the caller)."""
    down = phase != PH_SWING and phase != PH_LIFT_OFF
    return down, (0.0 if down else min_swing_time)


def ankle_ahead(ankle_x: float, hip_x: float, vx: float, backward_steps: bool) -> bool:
    """The touchdown rule's "ankle ahead of the hip": in +x (SPEC §6: toe scuffs behind the hip
    fake steps otherwise), or with ``backward_steps`` in the direction the robot moves, so that
    a swing foot behind the hip may land while the centre of mass moves backwards (``vx < 0``,
    m/s) and the robot can step back after a backward push."""
    if backward_steps and vx < 0.0:
        return ankle_x < hip_x
    return ankle_x > hip_x


def touchdown_ready(phase: int, foot: int, ankle_ahead: bool, swing_time: float,
                    min_swing_time: float) -> bool:
    """Whether the leg lands now: in SWING, a debounced contact, the ankle ahead of the hip
    (SPEC §6: toe scuffs behind the hip fake steps otherwise) and long enough in the air."""
    return (phase == PH_SWING and foot != FC_TOE_OFF and ankle_ahead
            and swing_time >= min_swing_time)


def advance(phase: int, foot: int, phase_time: float, swing_time: float, struck: bool,
            other_struck: bool, com_past_toe: bool, spring_force: float, dt: float,
            loading_timeout: float, max_trailing_time: float,
            max_lift_off_time: float) -> tuple[int, float, float]:
    """One step's transition of one leg (the diagram above); returns the new ``(phase,
    phase_time, swing_time)`` (times in the phase and since the leg left stance, s).

    ``struck``: this leg touches down now (:func:`touchdown_ready`); ``other_struck``: the
    other leg does; ``com_past_toe``: the CoM is ahead of this foot's toe (push-off trigger);
    ``spring_force``: this leg's axial spring force (N), which ends double support when it
    reaches zero.
    """
    phase_time += dt
    swing_time += dt
    new = -1
    if phase == PH_SWING:
        if struck:
            new = PH_LOADING
    elif phase == PH_LIFT_OFF:
        if foot == FC_TOE_OFF or phase_time >= max_lift_off_time:
            new = PH_SWING
    elif phase == PH_TRAILING:
        if foot == FC_TOE_OFF:
            new = PH_SWING
            swing_time = 0.0
        elif spring_force <= 0.0 or phase_time >= max_trailing_time:
            new = PH_LIFT_OFF
            swing_time = 0.0
    elif other_struck:  # LOADING, STANCE or PUSH_OFF: the other leg takes over
        new = PH_TRAILING
    elif phase == PH_LOADING:
        if foot == FC_FOOT_FLAT or phase_time >= loading_timeout:
            new = PH_PUSH_OFF if com_past_toe else PH_STANCE
    elif phase == PH_STANCE:
        if com_past_toe:
            new = PH_PUSH_OFF
    if new >= 0:
        return new, 0.0, swing_time
    return phase, phase_time, swing_time


# --- the 5-link's leg modes (no foot conditions: one point-foot contact per leg) -------------
MODE_SWING, MODE_STANCE, MODE_TRAILING = range(3)
FIVE_LINK_MODES: tuple[str, ...] = ("swing", "stance", "trailing")  # by code


def five_link_touchdown(in_swing: bool, contact: bool, swing_time: float,
                        min_swing_time: float, ahead: bool, extended: bool,
                        extended_only: bool) -> bool:
    """A 5-link swing foot lands: (debounced) contact while ahead of the hip after
    ``min_swing_time``, and (``extended_only``) with the leg extended for landing."""
    return (in_swing and contact and swing_time >= min_swing_time and ahead
            and (extended or not extended_only))


def five_link_trailing_ends(spring_force: float, contact: bool, trailing_time: float,
                            max_trailing_time: float) -> bool:
    """Double support ends for the 5-link's trailing leg (it starts its swing): its spring is
    unloaded, its foot has lifted or ``max_trailing_time`` has passed."""
    return spring_force <= 0.0 or not contact or trailing_time > max_trailing_time


def stance_leg(pa: Phase, pb: Phase, time_a: float, time_b: float) -> int | None:
    """The leading support leg of a pair of phases: the one in LOADING/STANCE/PUSH_OFF (the
    newer, shorter ``time_*`` in its phase, if both), else the TRAILING one, else None (both in
    the air)."""
    if pa in STANCE_PHASES and pb in STANCE_PHASES:
        return 0 if time_a <= time_b else 1
    if pa in STANCE_PHASES:
        return 0
    if pb in STANCE_PHASES:
        return 1
    if pa is Phase.TRAILING:
        return 0
    if pb is Phase.TRAILING:
        return 1
    return None


def pair_thesis_state(pa: Phase, pb: Phase) -> int:
    """Thesis S1-S4 of a pair of phases, either leg the swinging one (0 outside the cycle)."""
    if pa in SWING_PHASES or pa is Phase.LOADING:
        s = thesis_state(pa, pb)
        if s:
            return s
    return thesis_state(pb, pa)


def thesis_state(leg1: Phase, leg2: Phase) -> int:
    """Thesis state S1-S4 with ``leg1`` the leg that swings (or just struck), else 0.

    0 covers pairs outside the thesis cycle (both legs in the air, both in full stance).
    """
    if leg1 is Phase.LIFT_OFF and leg2 in STANCE_PHASES:
        return 1
    if leg1 is Phase.SWING:
        if leg2 is Phase.LOADING or leg2 is Phase.STANCE:
            return 2
        if leg2 is Phase.PUSH_OFF:
            return 3
        return 0
    if leg1 is Phase.LOADING and (leg2 is Phase.TRAILING or leg2 in SWING_PHASES):
        return 4
    return 0


class Debounce:
    """A boolean that follows its raw input only after ``on_steps`` / ``off_steps`` updates in a
    row that disagree with it (rising / falling)."""

    __slots__ = ("on_steps", "off_steps", "value", "_count")

    def __init__(self, on_steps: int, off_steps: int, value: bool = False) -> None:
        for name, n in (("on_steps", on_steps), ("off_steps", off_steps)):
            if not isinstance(n, int) or n < 1:
                raise ValueError(f"{name} must be an int >= 1, got {n!r}")
        self.on_steps = on_steps
        self.off_steps = off_steps
        self.value = value
        self._count = 0

    def reset(self, value: bool) -> None:
        self.value = value
        self._count = 0

    def update(self, raw: bool) -> bool:
        self.value, self._count = debounce(self.value, self._count, raw, self.on_steps,
                                           self.off_steps)
        return self.value


@dataclass(frozen=True)
class FSMParams:
    """Timing of the FSM (seconds). None of these is in the thesis; see
    docs/thesis-notes-seven-link.md.

    ``contact_on_time`` / ``contact_off_time``: debounce of each heel/toe contact (making /
    breaking). ``min_swing_time``: a touchdown counts only this long after the leg left stance
    (toe scuffs right after lift-off are not steps). ``loading_timeout``: a foot that lands on a
    crest may never get flat; it counts as flat after this. ``max_trailing_time``: the trailing
    leg leaves double support after at most this (SPEC §6: 0.25 s). ``max_lift_off_time``: a
    dragging toe stops blocking touchdown after this. ``backward_steps`` (not the default): a
    touchdown behind the hip counts while the robot moves backwards (:func:`ankle_ahead`).
    """

    contact_on_time: float = 0.002
    contact_off_time: float = 0.01
    min_swing_time: float = 0.1
    loading_timeout: float = 0.15
    max_trailing_time: float = 0.25
    max_lift_off_time: float = 0.1
    backward_steps: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.backward_steps, bool):
            raise ValueError(f"backward_steps must be True or False, got "
                             f"{self.backward_steps!r}")
        for name in ("contact_on_time", "contact_off_time", "min_swing_time", "loading_timeout",
                     "max_trailing_time", "max_lift_off_time"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0.0 and value < float("inf")):
                raise ValueError(f"{name} must be a finite number >= 0 s, got {value!r}")


def _steps(duration: float, dt: float) -> int:
    return max(1, int(round(duration / dt)))


class LegFSM:
    """The state machine of one leg; :class:`GaitFSM` runs two and passes touchdowns across."""

    __slots__ = ("dt", "params", "heel", "toe", "phase", "foot", "phase_time", "swing_time",
                 "struck", "_min_swing", "_loading_timeout", "_max_trailing", "_max_lift_off",
                 "_phase", "_foot")

    def __init__(self, dt: float, params: FSMParams | None = None) -> None:
        if not (isinstance(dt, int | float) and 0.0 < dt < float("inf")):
            raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
        self.dt = float(dt)
        self.params = params if params is not None else FSMParams()
        p = self.params
        self.heel = Debounce(_steps(p.contact_on_time, dt), _steps(p.contact_off_time, dt))
        self.toe = Debounce(_steps(p.contact_on_time, dt), _steps(p.contact_off_time, dt))
        self._min_swing = p.min_swing_time
        self._loading_timeout = p.loading_timeout
        self._max_trailing = p.max_trailing_time
        self._max_lift_off = p.max_lift_off_time
        self.phase = Phase.SWING
        self.foot = FootCondition.TOE_OFF
        self._phase = PH_SWING  # the codes of phase and foot, for the rules
        self._foot = FC_TOE_OFF
        self.phase_time = 0.0  # time in the current phase (s)
        self.swing_time = 0.0  # time since the leg last left stance (s)
        self.struck = False  # touched down at the last update
        self.reset(Phase.SWING)

    def reset(self, phase: Phase, heel: bool | None = None, toe: bool | None = None) -> None:
        """Start in ``phase``; the contacts default to what the phase implies (foot flat in a
        stance phase, clear in swing)."""
        if not isinstance(phase, Phase):
            raise ValueError(f"phase must be one of {[p.value for p in Phase]}, got {phase!r}")
        code = _PHASE_CODE[phase]
        down, self.swing_time = reset_state(code, self._min_swing)
        self.heel.reset(down if heel is None else heel)
        self.toe.reset(down if toe is None else toe)
        self._foot = foot_code(self.heel.value, self.toe.value)
        self.foot = FOOT_ORDER[self._foot]
        self.phase = phase
        self._phase = code
        self.phase_time = 0.0
        self.struck = False

    @property
    def phase_code(self) -> int:
        """The phase as its code (``PH_*``), what the compiled rules and the robots'
        ``leg_command`` take."""
        return self._phase

    def sense(self, heel_raw: bool, toe_raw: bool) -> FootCondition:
        """Debounce this step's raw contacts; returns the foot condition."""
        self._foot = foot_code(self.heel.update(heel_raw), self.toe.update(toe_raw))
        self.foot = FOOT_ORDER[self._foot]
        return self.foot

    def touchdown_ready(self, ankle_ahead: bool) -> bool:
        """Whether the leg lands now: in SWING, a debounced contact, the ankle ahead of the hip
        (SPEC §6: toe scuffs behind the hip fake steps otherwise) and long enough in the air."""
        return touchdown_ready(self._phase, self._foot, ankle_ahead, self.swing_time,
                               self._min_swing)

    def advance(self, struck: bool, other_struck: bool, com_past_toe: bool,
                spring_force: float) -> Phase:
        """Take this step's transition (after :meth:`sense` of both legs).

        ``struck``: this leg touches down now (from :meth:`touchdown_ready`); ``other_struck``:
        the other leg does; ``com_past_toe``: the CoM is ahead of this foot's toe (push-off
        trigger); ``spring_force``: this leg's axial spring force (N), which ends double support
        when it reaches zero.
        """
        self.struck = struck
        self._phase, self.phase_time, self.swing_time = advance(
            self._phase, self._foot, self.phase_time, self.swing_time, struck, other_struck,
            com_past_toe, spring_force, self.dt, self._loading_timeout, self._max_trailing,
            self._max_lift_off)
        self.phase = PHASE_ORDER[self._phase]
        return self.phase


class GaitFSM:
    """Two :class:`LegFSM` that tell each other only about touchdowns (thesis S4: the other
    heel striking hands the stance over)."""

    __slots__ = ("legs", "touchdowns")

    def __init__(self, dt: float, params: FSMParams | None = None) -> None:
        self.legs: tuple[LegFSM, LegFSM] = (LegFSM(dt, params), LegFSM(dt, params))
        self.touchdowns = 0

    def reset(self, stance_leg: int) -> None:
        """Start with leg ``stance_leg`` (0 or 1) flat on the ground and the other in swing."""
        if stance_leg not in (0, 1):
            raise ValueError(f"stance_leg must be 0 or 1, got {stance_leg!r}")
        self.legs[stance_leg].reset(Phase.STANCE)
        self.legs[1 - stance_leg].reset(Phase.SWING)
        self.touchdowns = 0

    def update(self, heel: tuple[bool, bool], toe: tuple[bool, bool],
               ankle_ahead: tuple[bool, bool], com_past_toe: tuple[bool, bool],
               spring_force: tuple[float, float]) -> tuple[Phase, Phase]:
        """One step; every argument is a (leg 0, leg 1) pair. Returns both phases."""
        a, b = self.legs
        a.sense(heel[0], toe[0])
        b.sense(heel[1], toe[1])
        struck_a = a.touchdown_ready(ankle_ahead[0])
        struck_b = b.touchdown_ready(ankle_ahead[1])
        self.touchdowns += struck_a + struck_b
        return (a.advance(struck_a, struck_b, com_past_toe[0], spring_force[0]),
                b.advance(struck_b, struck_a, com_past_toe[1], spring_force[1]))

    @property
    def phases(self) -> tuple[Phase, Phase]:
        return self.legs[0].phase, self.legs[1].phase

    @property
    def stance_leg(self) -> int | None:
        """The leading support leg: the one in LOADING/STANCE/PUSH_OFF (the newer if both),
        else the TRAILING one, else None (both in the air)."""
        a, b = self.legs
        return stance_leg(a.phase, b.phase, a.phase_time, b.phase_time)

    @property
    def thesis_state(self) -> int:
        """Thesis S1-S4 of the current pair of phases (0 outside the cycle)."""
        return pair_thesis_state(*self.phases)
