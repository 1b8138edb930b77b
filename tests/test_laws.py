"""Scalar control laws: VBLA, force direction, feasible set, springs, retraction profiles.

Each law is written once (controllers/laws.py) and compiled by numba into the step kernels;
these tests hold the laws to the thesis's equations, and the compiled laws to the Python ones
bit for bit (tests/test_trajectory_regression.py holds whole trajectories).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from bipedenv.controllers import laws
from bipedenv.controllers.five_link import FiveLinkParams
from bipedenv.controllers.laws import (
    HALF_PI,
    ankle_damped,
    ankle_push_off,
    ankle_swing,
    clip_beta,
    feasible_beta_interval,
    five_link_stance_rest,
    five_link_swing_length,
    force_direction,
    grf_polar,
    polar_jt_torque,
    polar_state,
    polar_to_world,
    preloaded_rest_length,
    ramped_rest_length,
    retraction_five_link,
    retraction_seven_link,
    seven_link_swing_length,
    spring_damper,
    spring_damper_tracking,
    stance_law,
    swing_angle_pd,
    vbla_touchdown_angle,
)
from bipedenv.controllers.seven_link import SevenLinkParams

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


@pytest.mark.parametrize("bad", [{"mu": -0.1}, {"mu": 1.5}, {"rest_length": 0.0},
                                 {"friction": 0.0}])
@pytest.mark.parametrize("params", [FiveLinkParams, SevenLinkParams])
def test_law_inputs_are_checked_where_parameters_enter(params: type, bad: dict[str, float]) -> None:
    """The laws check nothing (a compiled law must cost the kernel no extra branch); the
    parameter classes reject what the laws are undefined for (VBLA's mu and leg length, the
    friction cone's coefficient)."""
    with pytest.raises(ValueError, match=next(iter(bad))):
        params(**bad)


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
    # too narrow or empty (a leg lying flat, a tight cone): the midpoint
    lo, hi = feasible_beta_interval(-0.2, 0.3)
    assert lo + margin > hi - margin
    assert clip_beta(1.0, -0.2, 0.3, margin) == 0.5 * (lo + hi)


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


def test_stance_law_is_the_spring_and_force_direction_control() -> None:
    """F_r = k (L0 - L) - k_d Ldot >= 0, beta = eta + beta_tilde (eq. 2.13) in the feasible set,
    F_t = -F_r tan(beta): the GRF points at alpha - beta."""
    k, kd, rest = 7500.0, 100.0, 0.37
    foot, com = (0.05, 0.0), (0.0, 0.4)
    for length, rate, bt in ((0.35, 0.1, 0.05), (0.36, -0.2, -0.3), (0.38, 0.0, 0.1)):
        alpha = 1.7
        radial, tangential, beta = stance_law(k, kd, rest, length, rate, alpha, foot[0], foot[1],
                                              com[0], com[1], bt, 0.5, 0.05)
        assert radial == spring_damper(k, kd, rest, length, rate)
        eta = alpha - math.atan2(com[1] - foot[1], com[0] - foot[0])
        assert beta == clip_beta(eta + bt, alpha, 0.5, 0.05)
        assert tangential == grf_polar(radial, beta)
    assert stance_law(k, kd, rest, 0.38, 0.0, 1.7, 0.0, 0.0, 0.0, 0.4, 0.0, None, 0.05)[:2] == (
        0.0, 0.0)  # unloaded: no force at all


def test_swing_spring_tracks_target_and_its_rate() -> None:
    assert spring_damper_tracking(100.0, 10.0, 0.5, 0.2, 0.45, 0.1) == pytest.approx(
        100.0 * 0.05 + 10.0 * 0.1)


def test_seven_link_swing_length_rate_is_the_profiles_derivative() -> None:
    """The rate of L_d(psi_tilde(alpha)) is dL_d/dalpha alphadot (finite differences)."""
    L0, frac, window, ref = 0.55, 0.2, math.pi / 3, -math.pi / 40
    for alpha in (1.3, 1.5, 1.7, 1.9):
        target, rate = seven_link_swing_length(alpha, 2.0, ref, L0, frac, window)
        psi_tilde = (HALF_PI - alpha) + ref
        assert target == retraction_seven_link(psi_tilde, L0, frac * L0, window)
        h = 1e-6
        up = seven_link_swing_length(alpha + h, 2.0, ref, L0, frac, window)[0]
        down = seven_link_swing_length(alpha - h, 2.0, ref, L0, frac, window)[0]
        assert rate == pytest.approx((up - down) / (2 * h) * 2.0, rel=1e-5, abs=1e-9)
    assert seven_link_swing_length(0.5, 2.0, ref, L0, frac, window) == (L0, 0.0)  # outside


def test_five_link_rest_lengths() -> None:
    L0 = 0.37
    # engaged 0.005..0.03 m compressed relative to the touchdown length, at most L0
    assert five_link_stance_rest(L0, 0.30, 0.03, 0.005) == pytest.approx(0.33)
    assert five_link_stance_rest(L0, 0.36, 0.03, 0.005) == L0
    assert five_link_stance_rest(L0, 0.38, 0.03, 0.005) == pytest.approx(0.385)
    # a shortened rest length returns to L0 over the ramp, a long one stays
    assert ramped_rest_length(0.33, L0, 0.8, 0.0) == 0.33
    assert ramped_rest_length(0.33, L0, 0.8, 0.4) == pytest.approx(0.35)
    assert ramped_rest_length(0.33, L0, 0.8, 5.0) == pytest.approx(L0)
    assert ramped_rest_length(0.385, L0, 0.8, 0.4) == 0.385
    assert ramped_rest_length(0.33, L0, 0.0, 0.4) == 0.33
    assert preloaded_rest_length(0.55, 0.50, 0.03) == 0.55
    assert preloaded_rest_length(0.55, 0.54, 0.03) == pytest.approx(0.57)


def test_five_link_swing_length_latches() -> None:
    p = FiveLinkParams()
    args = (p.rest_length, p.retracted_fraction, p.scuff_fraction, p.extend_angle,
            p.extend_lead, True, p.swing_clearance)
    # behind the hip: retracted (thesis 0.8 L0), no latch
    assert five_link_swing_length(-0.2, 1.8, False, False, False, 0.0, *args) == (
        pytest.approx(0.8 * p.rest_length), False, False)
    # past pi/18: extended, and it stays extended
    target, ext, scuff = five_link_swing_length(0.2, 1.8, False, False, False, 0.0, *args)
    assert (target, ext, scuff) == (p.rest_length, True, False)
    assert five_link_swing_length(-0.2, 1.8, False, True, False, 0.0, *args)[0] == p.rest_length
    # contact before extension: a scuff, the foot lifted to scuff_fraction L0
    target, ext, scuff = five_link_swing_length(-0.1, 1.8, True, False, False, 0.0, *args)
    assert scuff and not ext and target == pytest.approx(p.scuff_fraction * p.rest_length)
    # clearance: the retracted foot stays swing_clearance above the support foot's level
    target = five_link_swing_length(-0.2, 1.8, False, False, False, 0.3, *args)[0]
    assert target == pytest.approx((0.3 - p.swing_clearance) / math.cos(-0.2))


def test_ankle_laws() -> None:
    """Thesis ch. 4: push-off u = k_a (q_p - q) - d_a qdot, heel strike / foot flat
    u = -d_a qdot, swing u = -k_a (q - q_sw) - d_a qdot."""
    assert ankle_push_off(15.0, 1.5, -0.3, -0.1, 2.0) == pytest.approx(15 * -0.2 - 3.0)
    assert ankle_damped(1.5, 2.0) == -3.0
    assert ankle_swing(15.0, 1.5, 0.5, 0.3, -1.0) == pytest.approx(15 * 0.2 + 1.5)


def test_polar_state_and_jacobian_transpose() -> None:
    """L, alpha and their rates of d = (dx, dz); the polar JT equals J^T of the world force."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        dx, dz, vx, vz = rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.5), *rng.normal(size=2)
        length, alpha, rate, arate = polar_state(dx, dz, vx, vz)
        assert length == pytest.approx(math.hypot(dx, dz))
        assert alpha == pytest.approx(math.atan2(dz, dx))
        h = 1e-7
        assert rate == pytest.approx((math.hypot(dx + h * vx, dz + h * vz) - length) / h,
                                     rel=1e-5, abs=1e-6)
        assert arate == pytest.approx((math.atan2(dz + h * vz, dx + h * vx) - alpha) / h,
                                      rel=1e-5, abs=1e-6)
        jx, jz, radial, tau_alpha = rng.normal(size=4)
        fx, fz = polar_to_world(alpha, radial, tau_alpha / length)
        assert polar_jt_torque(dx, dz, length, jx, jz, radial, tau_alpha) == pytest.approx(
            jx * fx + jz * fz)


def test_compiled_laws_are_the_python_laws_bit_for_bit() -> None:
    """The kernels' laws are these functions compiled (controllers.kernels registers them):
    the same inputs give the same bits in both."""
    import bipedenv.controllers.kernels  # noqa: F401  (registers the laws with numba)
    from numba import njit

    def all_laws(a: Any) -> tuple:  # type: ignore[type-arg]
        # a[18] < 5 always: None, which numba types as the kernels' Optional friction cone
        no_cone = None if a[18] < 5.0 else a[11]
        return (laws.stance_law(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9],
                                a[10], a[11], a[12]),
                laws.stance_law(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9],
                                a[10], no_cone, a[12]),
                laws.vbla_touchdown_angle(a[13], a[14], a[15], a[2], 9.81),
                laws.seven_link_swing_length(a[5], a[13], -a[10], a[2], 0.2, a[16]),
                laws.five_link_swing_length(a[5] - HALF_PI, a[17], a[18] > 0.0, False, False,
                                            a[9], a[2], 0.8, 0.6, a[16], 0.1, True, 0.07),
                laws.polar_state(a[6], a[9], a[13], a[14]),
                laws.polar_to_world(a[5], a[0], a[1]))

    compiled = njit(all_laws)

    def python(a: np.ndarray) -> tuple:  # type: ignore[type-arg]
        return all_laws([float(x) for x in a])  # plain Python floats through the Python laws

    rng = np.random.default_rng(1)
    lo = np.array([5e3, 50, 0.3, 0.28, -1, 1.0, -0.2, -0.05, -0.1, 0.3, -0.5, 0.2, 0.0, -1, -1,
                   0.0, 0.5, 1.2, -1])
    hi = np.array([2e4, 200, 0.6, 0.6, 1, 2.2, 0.2, 0.05, 0.1, 0.6, 0.5, 1.0, 0.1, 2, 1, 1.0,
                   1.5, 2.0, 1])
    for _ in range(300):
        a = rng.uniform(lo, hi)
        assert repr(compiled(a)) == repr(python(a))
