"""Tests of the BTSLIP template (thesis chapter 2): model, events, fixed point, controllers."""

from __future__ import annotations

import importlib.util
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from bipedenv.controllers.btslip import (
    BTSLIPParams,
    Controller,
    FDCController,
    FDCParams,
    PassiveController,
    PeriodicGait,
    Push,
    RoughGround,
    SimResult,
    VPPController,
    VPPParams,
    energy,
    find_periodic_gait,
    grf_trunk_moment,
    leg_geometry,
    nontrivial_eigenvalues,
    poincare_map,
    return_map_jacobian,
    simulate,
    simulate_from_vlo,
    tan_beta_vpp,
    vlo_to_state,
)
from bipedenv.controllers.btslip_control import (
    CombinedController,
    DLQRWeights,
    GaitReference,
    design_dlqr,
    linearise_gait,
)

P18 = BTSLIPParams(k=18000.0)
SPEED = 1.1555


@pytest.fixture(scope="module")
def gait() -> PeriodicGait:
    return find_periodic_gait(P18, SPEED)


@pytest.fixture(scope="module")
def jacobians(gait: PeriodicGait) -> tuple[np.ndarray, np.ndarray]:
    return linearise_gait(gait)


# ---------------------------------------------------------------------------------- model


def _stride_energy(gait: PeriodicGait, ctrl: Controller) -> tuple[SimResult, np.ndarray]:
    """One VLO -> VLO stride from the periodic gait's VLO with ``ctrl``, and E along it."""
    res = simulate_from_vlo(
        gait.S, P18, ctrl, t_end=2.0, stop="vlo", rtol=1e-11, atol=1e-12, max_step=0.005
    )
    E = np.array(
        [
            energy(X, [(xf, yf) for _, xf, yf in res.stance_sets[sg]], P18)
            for X, sg in zip(res.X, res.seg, strict=True)
        ]
    )
    return res, E


def test_passive_spring_mass_conserves_energy_over_a_stride(gait: PeriodicGait) -> None:
    res, E = _stride_energy(gait, PassiveController(P18))
    assert res.reason == "stop"
    kinds = [e.kind for e in res.events if e.kind != "ds_mid"]
    assert kinds[:2] == ["touchdown", "takeoff"]  # a full stride with double support
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-6
    # the hip torque is what breaks conservation: the VPP law does work on the trunk
    _, Ev = _stride_energy(gait, VPPController(P18))
    assert np.max(np.abs(Ev - Ev[0])) / Ev[0] > 1e-4


def test_events_in_order_and_feet_fixed(gait: PeriodicGait) -> None:
    res = simulate_from_vlo(
        gait.S, P18, VPPController(P18), t_end=5.0, stop="vlo", n_stop=4, rtol=1e-9, atol=1e-11
    )
    assert res.reason == "stop" and not res.fell
    ev = [e for e in res.events if e.kind in ("touchdown", "takeoff", "vlo")]
    assert [e.kind for e in ev] == ["touchdown", "takeoff", "vlo"] * 4
    # touchdown by the swing leg, takeoff by the trailing (old stance) leg, VLO on the new one
    for i in range(4):
        td, to, vlo = ev[3 * i : 3 * i + 3]
        assert td.leg == (i + 1) % 2 and to.leg == i % 2 and vlo.leg == td.leg
        assert td.t < to.t < vlo.t
    times = [e.t for e in res.events]
    assert times == sorted(times)
    # feet: on the ground, at rest length at touchdown, and fixed for the whole stance
    positions: dict[tuple[int, int], tuple[float, float]] = {}
    for n_set, st in enumerate(res.stance_sets):
        for leg, xf, yf in st:
            assert yf == pytest.approx(0.0, abs=1e-9)
            touch = max(f[3] for f in res.feet if f[0] == leg and f[3] <= _set_start(res, n_set))
            key = (leg, round(touch * 1e6))
            assert positions.setdefault(key, (xf, yf)) == (xf, yf)
    for e in res.events:
        if e.kind in ("touchdown", "takeoff"):
            foot = [f for f in res.feet if f[0] == e.leg and f[3] <= e.t][-1]
            assert leg_geometry(e.X, foot[1], foot[2], P18.r_h)[0] == pytest.approx(
                P18.L0, abs=1e-8
            )
    # step lengths grow monotonically: every new foot lands ahead of the previous one
    xs = [f[1] for f in res.feet]
    assert all(b > a + 0.3 for a, b in zip(xs, xs[1:], strict=False))


def _set_start(res: SimResult, n_set: int) -> float:
    idx = np.flatnonzero(res.seg == n_set)
    return float(res.t[idx[0]]) if idx.size else math.inf


def test_touchdown_is_a_downward_crossing_only(gait: PeriodicGait) -> None:
    # in the symmetric gait the trailing leg lifts off exactly at touchdown height; an event that
    # also fired on upward crossings would land the swing leg at once
    res = simulate_from_vlo(
        gait.S,
        P18,
        VPPController(P18),
        t_end=2.0,
        stop="touchdown",
        n_stop=2,
        rtol=1e-10,
        atol=1e-12,
    )
    takeoff = next(e for e in res.events if e.kind == "takeoff")
    second_td = [e for e in res.events if e.kind == "touchdown"][1]
    assert second_td.t - takeoff.t > 0.1
    assert not any(e.detail == "immediate" for e in res.events)


def test_fall_is_detected_as_an_event() -> None:
    X0 = vlo_to_state((1.06, math.pi / 2, 0.2, -0.5, 0.0), P18)  # far too slow: falls back
    res = simulate(P18, VPPController(P18), X0, [(0, 0.0, 0.0)], t_end=10.0)
    assert res.fell and res.events[-1].kind == "fall"
    assert res.reason in ("backward", "height", "tilt", "leg_collapsed")
    if res.reason == "backward":
        assert res.X_end[3] == pytest.approx(0.0, abs=1e-7)


def test_thesis_tan_beta_equals_vpp_geometry_and_moment_matches_grf() -> None:
    rng = np.random.default_rng(1)
    ctrl = VPPController(P18, VPPParams(r_vpp=0.17, gamma=0.2))
    ctrl.gamma = 0.2
    for _ in range(50):
        X = np.array(
            [
                rng.uniform(-0.3, 0.3),
                rng.uniform(0.95, 1.05),
                math.pi / 2 + rng.uniform(-0.3, 0.3),
                1.0,
                0.0,
                0.0,
            ]
        )
        geom = leg_geometry(X, 0.0, 0.0, P18.r_h)
        alpha = math.atan2(geom[2], geom[1])
        tb = ctrl.tan_betas(X, [geom])[0]
        assert tb == pytest.approx(
            tan_beta_vpp(geom[0], alpha - X[2], P18.r_h, 0.17, 0.2), rel=1e-10, abs=1e-12
        )
        f_s, tau = ctrl.leg_forces(X, [geom])[0]
        L, ca, sa = geom[:3]
        fx, fy = f_s * ca + tau / L * sa, f_s * sa - tau / L * ca
        eq27 = tau + P18.r_h * (fx * math.sin(X[2]) - fy * math.cos(X[2]))
        assert eq27 == pytest.approx(grf_trunk_moment(X, geom, f_s, tau), rel=1e-9, abs=1e-9)
        # and the GRF line passes through the VPP
        px, py = ctrl.vpp_point(X)
        assert fx * (py - 0.0) - fy * (px - 0.0) == pytest.approx(0.0, abs=1e-8 * abs(f_s))


# ---------------------------------------------------------------------------- periodic gait


def test_fixed_point_residual_and_eigenvalues(gait: PeriodicGait) -> None:
    assert gait.residual < 1e-8
    S1 = poincare_map(gait.S, P18, VPPController(P18))
    assert np.max(np.abs(S1 - gait.S)) < 1e-8
    assert gait.S[0] == pytest.approx(1.0783, abs=2e-4)
    assert gait.S[4] == pytest.approx(0.085, abs=2e-3)
    assert gait.step_length == pytest.approx(0.49, abs=0.01)
    Jm = return_map_jacobian(gait.S, P18, VPPController(P18))
    rest, trivial = nontrivial_eigenvalues(Jm)
    mags = np.sort(np.abs(np.linalg.eigvals(Jm)))
    assert np.sum(mags < 1.0 - 1e-5) == 4
    assert abs(trivial - 1.0) < 1e-5
    for z in (0.074 + 0.9693j, 0.6387 + 0.74j):  # thesis values
        assert np.min(np.abs(rest - z)) < 2e-3


def test_unstable_where_no_stable_gait_exists() -> None:
    # SPEC: no stable member for k = 13-14 kN/m; the scan must be able to say "unstable"
    p = BTSLIPParams(k=14000.0)
    g = find_periodic_gait(p, 1.10, rtol=1e-10, atol=1e-12)
    Jm = return_map_jacobian(g.S, p, VPPController(p), rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(nontrivial_eigenvalues(Jm)[0])) > 1.0


def test_dlqr_closed_loop_has_smaller_spectral_radius(
    jacobians: tuple[np.ndarray, np.ndarray],
) -> None:
    J_S, J_d = jacobians
    w = DLQRWeights()
    K, P = design_dlqr(J_S, J_d, w.Q, w.R)
    rho_open = np.max(np.abs(np.linalg.eigvals(J_S)))
    rho_closed = np.max(np.abs(np.linalg.eigvals(J_S - J_d @ K)))
    assert rho_open == pytest.approx(1.0, abs=1e-5)
    assert rho_closed < rho_open - 0.05
    assert np.all(np.linalg.eigvalsh(P) > 0)
    with pytest.raises(ValueError, match="J_S"):
        design_dlqr(J_S[:4], J_d, w.Q, w.R)


def test_combined_controller_stays_on_the_periodic_gait(
    gait: PeriodicGait,
    jacobians: tuple[np.ndarray, np.ndarray],
) -> None:
    # on the reference orbit the FL input is ~0 and DLQR leaves delta at delta*
    J_S, J_d = jacobians
    w = DLQRWeights()
    K, _ = design_dlqr(J_S, J_d, w.Q, w.R)
    ctrl = CombinedController(gait, K, GaitReference(gait))
    X0 = vlo_to_state(gait.S, P18)
    res = simulate(
        P18,
        ctrl,
        X0,
        [(0, 0.0, 0.0)],
        t_end=5.0,
        stop="vlo",
        n_stop=3,
        rtol=1e-8,
        atol=1e-10,
        method="RK45",
    )
    assert res.reason == "stop"
    S3 = np.array(res.events[-1].X)[1:]
    assert np.max(np.abs(S3 - gait.S)) < 1e-3
    assert ctrl.r_vpp == pytest.approx(0.1, abs=1e-3)


# ------------------------------------------------------------------------------------- FDC


def test_fdc_gives_restoring_moment_over_trunk_angle_grid() -> None:
    ctrl = FDCController(P18, FDCParams())
    vpp = VPPController(P18)
    vpp_upsets = False
    for phi_t in np.linspace(-0.6, 0.6, 13):
        if abs(phi_t) < 1e-9:
            continue
        for x_foot in np.linspace(-0.35, 0.35, 15):  # foot behind ... ahead of the hip
            X = np.array([0.0, 1.0, math.pi / 2 + phi_t, 1.0, 0.0, 0.0])
            xh = X[0] - P18.r_h * math.cos(X[2])
            geom = leg_geometry(X, xh + x_foot, 0.0, P18.r_h)
            if geom[0] >= P18.L0:
                continue
            f_s, tau = ctrl.leg_forces(X, [geom])[0]
            assert f_s > 0
            assert grf_trunk_moment(X, geom, f_s, tau) * phi_t < 0
            f_v, tau_v = vpp.leg_forces(X, [geom])[0]
            vpp_upsets |= grf_trunk_moment(X, geom, f_v, tau_v) * phi_t > 0
    # the thesis's argument: a fixed VPP can give an upsetting moment somewhere on this grid
    assert vpp_upsets


def test_fdc_direction_stays_feasible() -> None:
    ctrl = FDCController(P18, FDCParams(friction=0.6))
    for phi_t in (-1.2, -0.3, 0.3, 1.2):
        for x_foot in (-0.3, 0.0, 0.3):
            X = np.array([0.0, 1.0, math.pi / 2 + phi_t, 1.0, 0.0, 3.0])
            xh = X[0] - P18.r_h * math.cos(X[2])
            geom = leg_geometry(X, xh + x_foot, 0.0, P18.r_h)
            beta = ctrl.beta(X, geom)
            alpha = math.atan2(geom[2], geom[1])
            assert abs(beta) < math.pi / 2
            grf_dir = alpha - beta
            assert abs(grf_dir - math.pi / 2) <= math.atan(0.6) + 1e-12


def test_vbla_angle_near_thesis_attack_angle() -> None:
    ctrl = FDCController(P18, FDCParams())
    a = ctrl.attack_angle([0, 1, math.pi / 2, 1.15, 0.0, 0.0])
    assert math.degrees(a) == pytest.approx(70.0, abs=1.0)  # thesis table: 110 deg = 180 - 70


def test_rough_ground_bounds() -> None:
    g = RoughGround(h_max=0.02, x_start=1.0, x_end=12.0, seed=3)
    hs = np.array([g(x) for x in np.linspace(0, 13, 3000)])
    assert hs.min() >= 0 and hs.max() <= 0.02 + 1e-12 and hs.max() > 0.015
    assert g(0.5) == 0.0 and g(12.5) == 0.0


# ------------------------------------------------------------------------------- bad input


def test_bad_input_raises_value_error() -> None:
    with pytest.raises(ValueError, match="k"):
        BTSLIPParams(k=-1.0)
    with pytest.raises(ValueError, match="alpha0_deg"):
        VPPParams(alpha0_deg=120.0)
    with pytest.raises(ValueError, match="mu_vbla"):
        FDCParams(mu_vbla=1.5)
    with pytest.raises(ValueError, match="duration"):
        Push(1.0, (1.0, 1.0), 0.0)
    with pytest.raises(ValueError, match="stop must be one of"):
        simulate(P18, VPPController(P18), np.zeros(6) + 1, [(0, 0.0, 0.0)], stop="never")
    with pytest.raises(ValueError, match="speed"):
        find_periodic_gait(P18, -1.0)


def test_one_push_class() -> None:
    """The template, the env and the reference benchmark share controllers.pushes.Push."""
    from bipedenv.controllers.pushes import Push as TheOne

    from bipedenv.envs import Push as EnvPush

    assert Push is TheOne is EnvPush
    push = Push(1.0, (30.0, 100.0), 0.3, offset=-0.1)
    assert push.active(1.0) and push.active(1.29) and not push.active(1.3)
    assert (push.time, push.force, push.duration, push.offset) == (1.0, (30.0, 100.0), 0.3, -0.1)


# ------------------------------------------------------------------------------------- CLI


def _cli_main() -> Callable[[list[str]], int]:
    path = Path(__file__).resolve().parents[1] / "baselines" / "template_analysis.py"
    spec = importlib.util.spec_from_file_location("template_analysis", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


def test_cli_quick_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    main = _cli_main()
    assert main(["--quick", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    lam = np.array(out["eigenvalues"])
    assert lam.shape == (5, 2)
    mags = np.hypot(lam[:, 0], lam[:, 1])
    assert np.sum(mags < 1 - 1e-5) == 4 and np.min(np.abs(mags - 1)) < 1e-5
    assert out["vpp_push_survived"] is False
    assert out["combined_push_survived"] is True
    assert out["combined_rough_survived"] is True
    # FDC: no fall under the push (the gait it ends in is reported, see docs/template.md)
    assert out["fdc_push_no_fall"] is True
    assert isinstance(out["fdc_push_survived"], bool)
    assert out["fdc_rough_survived"] is True
    assert out["dlqr"]["spectral_radius_closed"] < out["dlqr"]["spectral_radius_open"]
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(
        [f.split("/")[-1] for f in out["figures"]]
    )
    assert len(out["figures"]) >= 6


def test_cli_rejects_bad_basin_size() -> None:
    main = _cli_main()
    with pytest.raises(ValueError, match="basin-n"):
        main(["--quick", "--basin-n", "0"])


def test_dlqr_on_the_fl_closed_loop_map_stabilises_it(gait: PeriodicGait) -> None:
    # the FL changes the return map; a DLQR designed on that map makes it contract
    from bipedenv.controllers.btslip_control import FLGains, linearise_closed_loop

    fl = FLGains(k1=40.0, k2=400.0, k3=20.0)
    J_S, J_d = linearise_closed_loop(gait, GaitReference(gait), fl)
    w = DLQRWeights()
    K, _ = design_dlqr(J_S, J_d, w.Q, w.R)
    rho_cl = np.max(np.abs(np.linalg.eigvals(J_S - J_d @ K)))
    assert rho_cl < 0.5 < np.max(np.abs(np.linalg.eigvals(J_S)))


def test_fdc_clip_is_the_laws_clip_with_the_axial_fallback() -> None:
    """The template clips with laws.clip_beta; without a friction cone that is its former own
    clip (sets A and B, written out here) bit for bit, and an empty set gives the axial force."""
    half_pi = 0.5 * math.pi
    rng = np.random.default_rng(5)
    empty = 0
    for margin in (1e-3, 0.05, 0.4):
        ctrl = FDCController(P18, FDCParams(margin=margin))
        for _ in range(400):
            X = np.array([0.0, 1.0, math.pi / 2 + rng.uniform(-1.5, 1.5), 1.0, 0.0,
                          rng.uniform(-5.0, 5.0)])
            xh = X[0] - P18.r_h * math.cos(X[2])
            # feet from below to above the hip: leg angles on both sides of horizontal
            geom = leg_geometry(X, xh + rng.uniform(-1.2, 1.2), rng.uniform(-0.5, 2.0), P18.r_h)
            alpha = math.atan2(geom[2], geom[1])
            eta = alpha - math.atan2(X[1] - geom[4], X[0] - geom[3])
            phi_t = max(-half_pi, min(half_pi, X[2] - ctrl.fdc.phi_ref))
            raw = eta - ctrl.fdc.c * phi_t - ctrl.fdc.d * X[5]
            lo = max(-half_pi + margin, alpha - (half_pi + half_pi) + margin)
            hi = min(half_pi - margin, alpha - (half_pi - half_pi) - margin)
            expected = 0.0 if lo > hi else min(hi, max(lo, raw))
            empty += lo > hi
            assert ctrl.beta(X, geom) == expected
    assert empty > 0
