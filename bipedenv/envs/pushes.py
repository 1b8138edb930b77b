"""External pushes on a body through ``xfrc_applied``: a fixed schedule and random pushes.

A push is a constant world-frame force in the sagittal plane, ``(fx, fz)`` in newtons, on a
named body for a duration. The thesis tests push the trunk, e.g. ``(-100, 300) N`` for 0.2 s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Push", "PushGenerator"]


@dataclass(frozen=True)
class Push:
    """Force ``(fx, fz)`` on ``body`` during ``[time, time + duration)`` (episode seconds)."""

    time: float
    force: tuple[float, float]
    duration: float = 0.2
    body: str = "trunk"

    def __post_init__(self) -> None:
        values = (self.time, self.duration, *self.force)
        if len(self.force) != 2 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"a push needs finite time, duration and (fx, fz), got {self!r}")
        if self.duration <= 0 or self.time < 0:
            raise ValueError(f"a push needs time >= 0 and duration > 0, got {self!r}")

    def active(self, t: float) -> bool:
        return self.time <= t < self.time + self.duration


def as_push(item: Push | dict) -> Push:
    """A :class:`Push` from itself or from a dict of its fields (as YAML configs give them)."""
    if isinstance(item, Push):
        return item
    if isinstance(item, dict):
        unknown = sorted(set(item) - {"time", "force", "duration", "body"})
        if unknown:
            raise ValueError(f"unknown push field(s) {unknown}; valid: time, force, duration, body")
        return Push(**{**item, "force": tuple(item["force"])})
    raise ValueError(f"a push must be a Push or a dict, got {item!r}")


class PushGenerator:
    """The pushes of one episode: the fixed schedule plus Poisson-timed random pushes.

    Random pushes arrive at ``rate`` per second (after ``random_start`` seconds, one at a time),
    with magnitude uniform in ``magnitude`` newtons, a direction uniform in the sagittal plane
    and the given duration, on ``body``.
    """

    def __init__(
        self,
        schedule: Sequence[Push],
        rate: float,
        magnitude: tuple[float, float],
        duration: float,
        body: str,
        random_start: float,
    ) -> None:
        if not (math.isfinite(rate) and rate >= 0):
            raise ValueError(f"push_rate must be a finite number >= 0, got {rate!r}")
        lo, hi = magnitude
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise ValueError(f"push_magnitude_range must be 0 <= low <= high, got {magnitude!r}")
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"push_duration must be a finite number > 0, got {duration!r}")
        self.schedule = tuple(schedule)
        self.rate = float(rate)
        self.magnitude = (float(lo), float(hi))
        self.duration = float(duration)
        self.body = body
        self.random_start = float(random_start)
        self._random: Push | None = None

    @property
    def enabled(self) -> bool:
        """Whether any push can happen (the env skips the per-step push update otherwise)."""
        return bool(self.schedule) or self.rate > 0

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(sorted({p.body for p in self.schedule} | {self.body}))

    def reset(self, rng: np.random.Generator) -> None:
        self._random = self._draw(self.random_start, rng)

    def _draw(self, after: float, rng: np.random.Generator) -> Push | None:
        if self.rate == 0:
            return None
        t = after + float(rng.exponential(1.0 / self.rate))
        angle = float(rng.uniform(-math.pi, math.pi))
        size = float(rng.uniform(*self.magnitude))
        force = (size * math.cos(angle), size * math.sin(angle))
        return Push(time=t, force=force, duration=self.duration, body=self.body)

    def active(self, t: float, rng: np.random.Generator) -> list[Push]:
        """The pushes acting at time ``t``; draws the next random push once one has ended."""
        if self._random is not None and t >= self._random.time + self._random.duration:
            self._random = self._draw(self._random.time + self._random.duration, rng)
        pushes = [p for p in self.schedule if p.active(t)]
        if self._random is not None and self._random.active(t):
            pushes.append(self._random)
        return pushes
