"""Scalar control laws: VBLA, force direction, feasible set, springs, retraction profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bipedenv.controllers.laws import (
    HALF_PI,
    clip_beta,
    feasible_beta_interval,
    force_direction,
    grf_polar,
    polar_to_world,
    retraction_five_link,
    retraction_seven_link,
    spring_damper,
    swing_angle_pd,
    vbla_touchdown_angle,
)

G = 9.81


def test_vbla_known_velocities() -> None:
    L = 0.37
    froude_speed = math.sqrt(G * L)
    # standing still: vertical leg
    assert vbla_touchdown_angle(0.0, 0.0, 0.5, L, G) == pytest.approx(HALF_PI)
    # V = (1, 0), mu = 0.5: O = (0.5, -0.5), the leg (foot->hip) points up-back at 135 deg
    assert vbla_touchdown_angle(froude_speed, 0.0, 0.5, L, G) == pytest.approx(0.75 * math.pi)
    # walking backwards mirrors it
    assert vbla_touchdown_angle(-froude_speed, 0.0, 0.5, L, G) == pytest.approx(0.25 * math.pi)
    # mu = 0: always along gravity; general case by hand
    assert vbla_touchdown_angle(1.3, -0.2, 0.0, L, G) == pytest.approx(HALF_PI)
    vx, vz, mu = 0.8, -0.1, 0.6
    ox = mu * vx / froude_speed
    oz = mu * vz / froude_speed - (1 - mu)
    expected = math.atan2(-oz, -ox)
    assert vbla_touchdown_angle(vx, vz, mu, L, G) == pytest.approx(expected)
    assert expected > HALF_PI  # forward walking puts the foot ahead of the hip


@pytest.mark.parametrize("bad", [{"mu": -0.1}, {"mu": 1.5}, {"leg_length": 0.0}])
def test_vbla_rejects_bad_input(bad: dict[str, float]) -> None:
    args = {"vx": 1.0, "vz": 0.0, "mu": 0.5, "leg_length": 0.37} | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        vbla_touchdown_angle(**args)


def test_force_direction_is_restoring_on_a_grid() -> None:
    c, d = 10.0, 1.0
    for phi in np.linspace(-0.5, 0.5, 21):
        if phi == 0.0:
            continue
        # rates of either sign that do not overpower the angle term (|d phidot| < c |phi|)
        for rate in (0.0, 0.5 * c * phi / d, -0.5 * c * phi / d, 2.0 * phi):
            beta_tilde = force_direction(phi, rate, c, d)
            assert phi * beta_tilde < 0.0


def test_force_direction_moment_about_com_opposes_the_lean() -> None:
    """With beta = eta + beta_tilde the GRF at the foot turns the trunk back (sign check of the
    whole chain: eta, beta, GRF angle alpha - beta, moment about the CoM)."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        foot = np.array([rng.uniform(-0.2, 0.2), 0.0])
        hip = np.array([0.0, rng.uniform(0.3, 0.37)])
        com = hip + np.array([rng.uniform(-0.03, 0.03), rng.uniform(0.0, 0.05)])
        leg = hip - foot
        alpha = math.atan2(leg[1], leg[0])
        gamma = math.atan2(com[1] - foot[1], com[0] - foot[0])
        phi = rng.choice([-1.0, 1.0]) * rng.uniform(0.01, 0.1)
        beta = (alpha - gamma) + force_direction(phi, 0.0, 10.0, 1.0)
        radial = 100.0
        fx, fz = polar_to_world(alpha, radial, grf_polar(radial, beta))
        r = foot - com
        moment = r[0] * fz - r[1] * fx  # counter-clockwise positive
        assert moment * phi < 0.0


def test_grf_points_at_alpha_minus_beta() -> None:
    for alpha in (1.2, HALF_PI, 1.9):
        for beta in (-0.6, -0.1, 0.0, 0.3, 0.7):
            fx, fz = polar_to_world(alpha, 50.0, grf_polar(50.0, beta))
            assert math.atan2(fz, fx) == pytest.approx(alpha - beta)


def test_feasible_set_clipping() -> None:
    margin = 0.05
    for alpha in np.linspace(0.4, math.pi - 0.4, 9):
        lo, hi = feasible_beta_interval(alpha)
        assert lo == pytest.approx(max(-HALF_PI, alpha - math.pi))
        assert hi == pytest.approx(min(HALF_PI, alpha))
        for beta in np.linspace(-3.0, 3.0, 61):
            clipped = clip_beta(beta, alpha, None, margin)
            assert abs(clipped) < HALF_PI  # set A
            assert 0.0 < alpha - clipped < math.pi  # set B: unilateral GRF
            if lo + margin <= beta <= hi - margin:
                assert clipped == beta  # inside: untouched
        # friction cone: the GRF stays within atan(mu) of the vertical
        mu = 0.4
        for beta in np.linspace(-3.0, 3.0, 61):
            clipped = clip_beta(beta, alpha, mu, 0.0)
            assert abs(alpha - clipped - HALF_PI) <= math.atan(mu) + 1e-12
    with pytest.raises(ValueError, match="friction"):
        feasible_beta_interval(1.0, friction=0.0)


def test_spring_damper_is_unilateral_and_damps() -> None:
    k, kd, rest = 7500.0, 100.0, 0.37
    assert spring_damper(k, kd, rest, 0.35, 0.0) == pytest.approx(150.0)
    # extending leg: damping lowers the push; shortening: raises it
    assert spring_damper(k, kd, rest, 0.35, 0.5) == pytest.approx(100.0)
    assert spring_damper(k, kd, rest, 0.35, -0.5) == pytest.approx(200.0)
    assert spring_damper(k, kd, rest, 0.38, 0.0) == 0.0  # cannot pull on the ground
    assert spring_damper(k, kd, rest, 0.38, 0.0, unilateral=False) == pytest.approx(-75.0)


def test_swing_pd_damps() -> None:
    assert swing_angle_pd(2.0, 1.8, 0.0, 60.0, 6.0) == pytest.approx(12.0)
    assert swing_angle_pd(2.0, 2.0, 1.0, 60.0, 6.0) == pytest.approx(-6.0)


def test_retraction_profiles() -> None:
    L0 = 0.37
    # 5-link: retracted through the thesis window and before it, extended after pi/18
    for psi in (-0.6, -math.pi / 9, 0.0, math.pi / 18):
        assert retraction_five_link(psi, L0, 0.8, math.pi / 18) == pytest.approx(0.8 * L0)
    assert retraction_five_link(math.pi / 18 + 1e-6, L0, 0.8, math.pi / 18) == L0
    # 7-link raised cosine: 0.8 L0 at the centre, L0 at and beyond the window's edges
    L0 = 0.55
    dl, window = 0.2 * L0, math.pi / 3
    assert retraction_seven_link(0.0, L0, dl, window) == pytest.approx(0.8 * L0)
    assert retraction_seven_link(window / 2 - 1e-9, L0, dl, window) == pytest.approx(L0)
    assert retraction_seven_link(window, L0, dl, window) == L0
    assert retraction_seven_link(window / 4, L0, dl, window) == pytest.approx(0.9 * L0)
