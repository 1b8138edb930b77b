"""Per-leg finite state machine of the 7-link walker (thesis chapter 4, Fig. "gait phases").

Pure Python: no MuJoCo, no numpy. The controller feeds it, once per physics step, each leg's raw
heel and toe contacts and three scalar facts (is the ankle ahead of the hip, has the CoM passed
this foot's toe, the leg's spring force); the FSM answers which control mode each leg is in.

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
    "Debounce",
    "FSMParams",
    "FootCondition",
    "GaitFSM",
    "LegFSM",
    "Phase",
    "STANCE_PHASES",
    "SWING_PHASES",
    "foot_condition",
    "thesis_state",
]


class FootCondition(StrEnum):
    """Foot condition from heel and toe contacts (thesis §4.3.1)."""

    HEEL_STRIKE = "heel_strike"
    FOOT_FLAT = "foot_flat"
    HEEL_OFF = "heel_off"
    TOE_OFF = "toe_off"


def foot_condition(heel: bool, toe: bool) -> FootCondition:
    """The thesis's foot condition for heel and toe contact flags."""
    if heel:
        return FootCondition.FOOT_FLAT if toe else FootCondition.HEEL_STRIKE
    return FootCondition.HEEL_OFF if toe else FootCondition.TOE_OFF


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
        if raw == self.value:
            self._count = 0
            return self.value
        self._count += 1
        if self._count >= (self.off_steps if self.value else self.on_steps):
            self.value = raw
            self._count = 0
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
    dragging toe stops blocking touchdown after this.
    """

    contact_on_time: float = 0.002
    contact_off_time: float = 0.01
    min_swing_time: float = 0.1
    loading_timeout: float = 0.15
    max_trailing_time: float = 0.25
    max_lift_off_time: float = 0.1

    def __post_init__(self) -> None:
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
                 "struck", "_min_swing", "_loading_timeout", "_max_trailing", "_max_lift_off")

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
        self.phase_time = 0.0  # time in the current phase (s)
        self.swing_time = 0.0  # time since the leg last left stance (s)
        self.struck = False  # touched down at the last update
        self.reset(Phase.SWING)

    def reset(self, phase: Phase, heel: bool | None = None, toe: bool | None = None) -> None:
        """Start in ``phase``; the contacts default to what the phase implies (foot flat in a
        stance phase, clear in swing)."""
        if not isinstance(phase, Phase):
            raise ValueError(f"phase must be one of {[p.value for p in Phase]}, got {phase!r}")
        down = phase not in SWING_PHASES
        self.heel.reset(down if heel is None else heel)
        self.toe.reset(down if toe is None else toe)
        self.foot = foot_condition(self.heel.value, self.toe.value)
        self.phase = phase
        self.phase_time = 0.0
        # A leg starting in swing may land at once (it is placed mid-stride by the caller).
        self.swing_time = self._min_swing if phase in SWING_PHASES else 0.0
        self.struck = False

    def sense(self, heel_raw: bool, toe_raw: bool) -> FootCondition:
        """Debounce this step's raw contacts; returns the foot condition."""
        self.foot = foot_condition(self.heel.update(heel_raw), self.toe.update(toe_raw))
        return self.foot

    def touchdown_ready(self, ankle_ahead: bool) -> bool:
        """Whether the leg lands now: in SWING, a debounced contact, the ankle ahead of the hip
        (SPEC §6: toe scuffs behind the hip fake steps otherwise) and long enough in the air."""
        return (self.phase is Phase.SWING and self.foot is not FootCondition.TOE_OFF
                and ankle_ahead and self.swing_time >= self._min_swing)

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.phase_time = 0.0

    def advance(self, struck: bool, other_struck: bool, com_past_toe: bool,
                spring_force: float) -> Phase:
        """Take this step's transition (after :meth:`sense` of both legs).

        ``struck``: this leg touches down now (from :meth:`touchdown_ready`); ``other_struck``:
        the other leg does; ``com_past_toe``: the CoM is ahead of this foot's toe (push-off
        trigger); ``spring_force``: this leg's axial spring force (N), which ends double support
        when it reaches zero.
        """
        dt = self.dt
        self.phase_time += dt
        self.swing_time += dt
        self.struck = struck
        phase = self.phase
        foot = self.foot
        if phase is Phase.SWING:
            if struck:
                self._enter(Phase.LOADING)
        elif phase is Phase.LIFT_OFF:
            if foot is FootCondition.TOE_OFF or self.phase_time >= self._max_lift_off:
                self._enter(Phase.SWING)
        elif phase is Phase.TRAILING:
            if foot is FootCondition.TOE_OFF:
                self._enter(Phase.SWING)
                self.swing_time = 0.0
            elif spring_force <= 0.0 or self.phase_time >= self._max_trailing:
                self._enter(Phase.LIFT_OFF)
                self.swing_time = 0.0
        elif other_struck:  # LOADING, STANCE or PUSH_OFF: the other leg takes over
            self._enter(Phase.TRAILING)
        elif phase is Phase.LOADING:
            if foot is FootCondition.FOOT_FLAT or self.phase_time >= self._loading_timeout:
                self._enter(Phase.PUSH_OFF if com_past_toe else Phase.STANCE)
        elif phase is Phase.STANCE:
            if com_past_toe:
                self._enter(Phase.PUSH_OFF)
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
        pa, pb = self.phases
        if pa in STANCE_PHASES and pb in STANCE_PHASES:
            return 0 if self.legs[0].phase_time <= self.legs[1].phase_time else 1
        if pa in STANCE_PHASES:
            return 0
        if pb in STANCE_PHASES:
            return 1
        if pa is Phase.TRAILING:
            return 0
        if pb is Phase.TRAILING:
            return 1
        return None

    @property
    def thesis_state(self) -> int:
        """Thesis S1-S4 of the current pair of phases (0 outside the cycle)."""
        pa, pb = self.phases
        if pa in SWING_PHASES or pa is Phase.LOADING:
            s = thesis_state(pa, pb)
            if s:
                return s
        return thesis_state(pb, pa)
