"""BTSLIP template analysis (thesis chapter 2): periodic gait, eigenvalues, pushes, FDC, basins.

    python baselines/template_analysis.py [--json] [--out DIR] [--quick]

Prints a table (or one JSON object with ``--json``) and writes PNG figures under ``--out``
(default docs/figures/template/). ``--quick`` shrinks the scans, sweeps and basin sample so the
run takes seconds (used by the tests); the headline experiments are the same in both modes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from bipedenv.controllers.btslip import (  # noqa: E402
    BTSLIPParams,
    Controller,
    FDCController,
    FDCParams,
    PeriodicGait,
    Push,
    RoughGround,
    SimResult,
    VPPController,
    VPPParams,
    find_periodic_gait,
    leg_geometry,
    nontrivial_eigenvalues,
    periodic_step,
    return_map_jacobian,
    simulate,
    state_to_vlo,
    vlo_to_state,
)
from bipedenv.controllers.btslip_control import (  # noqa: E402
    CombinedController,
    DLQRWeights,
    FLGains,
    GaitReference,
    design_dlqr,
    linearise_closed_loop,
    linearise_gait,
)
from matplotlib.figure import Figure  # noqa: E402

THESIS_EIGENVALUES = [
    (0.9992, 0.0),
    (0.074, 0.9693),
    (0.074, -0.9693),
    (0.6387, 0.7400),
    (0.6387, -0.7400),
]
K_NOMINAL = 18000.0
"""Leg stiffness [N/m] of the VPP gait: reproduces the thesis eigenvalues (SPEC §1)."""
V_NOMINAL = 1.1555
"""VLO speed [m/s] of the VPP gait (SPEC §1)."""
K_FDC = 12000.0
"""Leg stiffness [N/m] for FDC + VBLA: the thesis gives none; 10-12 kN/m pass all its tests."""
FL_GAINS = FLGains(k1=40.0, k2=400.0, k3=20.0)
"""FL error dynamics at 20 rad/s (critical), speed error at 20 1/s; the thesis gives no gains."""
SIM_RTOL, SIM_ATOL = 1e-7, 1e-9
"""Long runs use RK45 at these tolerances; the return map uses DOP853 at 1e-12."""
VPP_PUSHES = (Push(5.0, (-100.0, 300.0), 0.2), Push(10.0, (-100.0, 300.0), 0.2))
FDC_PUSHES = (Push(1.0, (30.0, 100.0), 0.3, offset=-0.1),
              Push(5.0, (30.0, 100.0), 0.3, offset=-0.1))
"""The thesis applies them "to the right foot"; a massless leg passes that on at the hip, so
they act at the hip (r_h = 0.1 m below the CoM) and also pitch the trunk."""
ROUGH_H = 0.02
"""Rough-ground amplitude [m] (thesis: h <= 2 cm)."""
ROUGH_X_END_COMBINED = 18.0
"""End of the rough patch for the combined-controller run [m] (~15 s, as in the thesis)."""
BASIN_SCALE = (0.01, 0.05, 0.1, 0.1, 0.3)
"""Half-widths of the uniform box of VLO perturbations (y, phi, xdot, ydot, phidot)."""


def run(params: BTSLIPParams, ctrl: Controller, X0: np.ndarray, **kw: Any) -> SimResult:
    kw.setdefault("rtol", SIM_RTOL)
    kw.setdefault("atol", SIM_ATOL)
    kw.setdefault("method", "RK45")
    ctrl.on_vlo(X0)  # the run starts at a VLO: let event-based control (DLQR) act on it
    return simulate(params, ctrl, X0, [(0, 0.0, 0.0)], **kw)


def keeps_walking(res: SimResult, t_end: float) -> bool:
    """No fall, and still stepping forward at the end: >= 5 VLOs in the last 5 s and a mean
    speed between them of at least 0.3 m/s (hopping in place does not count as walking)."""
    if res.fell or res.t_end < t_end - 1e-9:
        return False
    late = [e for e in res.vlo if e.t > t_end - 5.0]
    if len(late) < 5:
        return False
    return bool((late[-1].X[0] - late[0].X[0]) / (late[-1].t - late[0].t) >= 0.3)


def walks_without_flight(res: SimResult, t_end: float) -> bool:
    """``keeps_walking`` and no flight phase in the last 5 s (a walking, not a running gait)."""
    return bool(keeps_walking(res, t_end) and res.n_flights(after=t_end - 5.0) == 0)


def run_summary(res: SimResult, t_end: float = 20.0) -> dict:
    """Outcome of one run: walking / falling, flights, where and why it stopped, VLO count."""
    return {
        "survived": keeps_walking(res, t_end),
        "no_fall": not res.fell,
        "walking_without_flight": walks_without_flight(res, t_end),
        "n_flights": res.n_flights(),
        "t_end": res.t_end,
        "reason": res.reason,
        "n_vlo": len(res.vlo),
    }


def _sweep_entry(key: str, values: list, runs_: list[SimResult]) -> dict:
    ok = [keeps_walking(r, 20.0) for r in runs_]
    no_fl = [walks_without_flight(r, 20.0) for r in runs_]
    return {
        key: values,
        "survived": ok,
        "share": float(np.mean(ok)),
        "walking_without_flight": no_fl,
        "share_without_flight": float(np.mean(no_fl)),
    }


def vlo_errors(res: SimResult, S_star: np.ndarray) -> list[tuple[float, float]]:
    """(t, max_i |S_i - S*_i|) at every VLO."""
    return [(e.t, float(np.max(np.abs(state_to_vlo(e.X) - S_star)))) for e in res.vlo]


# ----------------------------------------------------------------------------------------------


def gait_section(params: BTSLIPParams, vpp: VPPParams) -> tuple[PeriodicGait, dict]:
    gait = find_periodic_gait(params, V_NOMINAL, vpp)
    Jm = return_map_jacobian(gait.S, params, VPPController(params, vpp))
    rest, trivial = nontrivial_eigenvalues(Jm)
    lam = np.concatenate([[trivial], rest])
    out = {
        "k": params.k,
        "vlo_speed": V_NOMINAL,
        "alpha0_deg": vpp.alpha0_deg,
        "r_vpp": vpp.r_vpp,
        "gamma": vpp.gamma,
        "fixed_point": dict(
            zip(("y", "phi", "xdot", "ydot", "phidot"), gait.S.tolist(), strict=True)
        ),
        "fixed_point_residual": gait.residual,
        "step_time": gait.step_time,
        "double_support_time": gait.ds_time,
        "step_length": gait.step_length,
        "mean_speed": gait.mean_speed,
        "eigenvalues": [[float(z.real), float(z.imag)] for z in lam],
        "eigenvalue_magnitudes": [float(abs(z)) for z in lam],
        "trivial_eigenvalue_minus_1": float(abs(trivial - 1.0)),
        "thesis_eigenvalues": [list(z) for z in THESIS_EIGENVALUES],
    }
    return gait, out


def stability_scan(ks: Sequence[float], vs: Sequence[float], vpp: VPPParams) -> dict:
    """Largest non-trivial |lambda| over (k, VLO speed); NaN where no symmetric gait exists."""
    grid = np.full((len(ks), len(vs)), np.nan)
    for i, k in enumerate(ks):
        p = BTSLIPParams(k=k)
        guess = (1.0783, 0.085)
        for j, v in enumerate(vs):
            try:
                g = find_periodic_gait(p, v, vpp, guess=guess, rtol=1e-10, atol=1e-12)
                Jm = return_map_jacobian(
                    g.S, p, VPPController(p, vpp), h=1e-5, rtol=1e-10, atol=1e-12
                )
            except RuntimeError:
                continue
            guess = (g.S[0], g.S[4])
            grid[i, j] = float(np.max(np.abs(nontrivial_eigenvalues(Jm)[0])))
    return {"k": list(ks), "vlo_speed": list(vs), "max_nontrivial_abs_eig": grid.tolist()}


def push_section(gait: PeriodicGait, quick: bool) -> tuple[dict, dict[str, SimResult]]:
    p = gait.params
    J_S, J_d = linearise_gait(gait)
    w = DLQRWeights()
    K, _ = design_dlqr(J_S, J_d, w.Q, w.R)
    rho = lambda A: float(np.max(np.abs(np.linalg.eigvals(A))))  # noqa: E731
    ref = GaitReference(gait)
    # the FL changes the return map the DLQR acts on: linearise that map too
    J_S_fl, J_d_fl = linearise_closed_loop(gait, ref, FL_GAINS)
    K_fl, _ = design_dlqr(J_S_fl, J_d_fl, w.Q, w.R)
    X0 = vlo_to_state(gait.S, p)

    def make(name: str) -> Controller:
        if name == "vpp":
            return VPPController(p, gait.vpp)
        return CombinedController(
            gait,
            K_fl if name == "combined_fl_map" else K,
            ref,
            fl=FL_GAINS,
            weights=w,
            use_dlqr=name != "fl_only",
            use_fl=name != "dlqr_only",
        )

    names = ("vpp", "combined", "combined_fl_map", "dlqr_only", "fl_only")
    results: dict[str, SimResult] = {}
    out: dict = {
        "J_S": J_S.tolist(),
        "J_delta": J_d.tolist(),
        "K": K.tolist(),
        "spectral_radius_open": rho(J_S),
        "spectral_radius_closed": rho(J_S - J_d @ K),
        "J_S_fl": J_S_fl.tolist(),
        "J_delta_fl": J_d_fl.tolist(),
        "K_fl_map": K_fl.tolist(),
        "spectral_radius_fl_map_open": rho(J_S_fl),
        "spectral_radius_fl_map_with_K": rho(J_S_fl - J_d_fl @ K),
        "spectral_radius_fl_map_with_K_fl_map": rho(J_S_fl - J_d_fl @ K_fl),
        "dlqr_weights": asdict(w),
        "fl_gains": asdict(FL_GAINS),
        "runs": {},
    }
    for name in names:
        res = run(p, make(name), X0, t_end=20.0, pushes=VPP_PUSHES, max_step=0.01)
        results[name] = res
        errs = vlo_errors(res, gait.S)
        per_push = []
        for ps in VPP_PUSHES:
            after = [e for t, e in errs if ps.time <= t < ps.time + 5.0]
            per_push.append(
                {
                    "t0": ps.time,
                    "max_vlo_error_per_stride": after,
                    "max_vlo_error": max(after) if after else None,
                    "last_stride_error": after[-1] if after else None,
                }
            )
        out["runs"][name] = {
            **run_summary(res),
            "after_push": per_push,
            "final_vlo_error": errs[-1][1] if errs else None,
        }
    sweep_names = ("vpp", "combined", "combined_fl_map") if not quick else ("vpp", "combined")
    # how much the result depends on where in the step the pushes land
    offsets = np.arange(0.0, 0.41, 0.05) if not quick else np.array([0.2])
    sweep = {}
    for name in sweep_names:
        runs_ = [
            run(
                p,
                make(name),
                X0,
                t_end=20.0,
                record=False,
                pushes=[replace(ps, time=ps.time + dt) for ps in VPP_PUSHES],
            )
            for dt in offsets
        ]
        sweep[name] = _sweep_entry("offsets_s", offsets.tolist(), runs_)
    out["push_phase_sweep"] = sweep
    # thesis Fig. "height_change": the combined controller on rough ground (<= 2 cm) to ~15 s
    seeds = [0, 1, 2, 3, 4] if not quick else [0]
    rough: dict = {"h_max": ROUGH_H, "x_range": [1.0, ROUGH_X_END_COMBINED], "seeds": seeds}
    for name in sweep_names:
        runs_ = [
            run(
                p,
                make(name),
                X0,
                t_end=20.0,
                max_step=0.01,
                record=(sd == 0),
                ground=RoughGround(h_max=ROUGH_H, x_start=1.0, x_end=ROUGH_X_END_COMBINED, seed=sd),
            )
            for sd in seeds
        ]
        results[f"rough_{name}"] = runs_[0]
        rough[name] = _sweep_entry("seeds", seeds, runs_)
    out["rough"] = rough
    out["_K"] = K
    out["_K_fl"] = K_fl
    out["_ref"] = ref
    return out, results


def fdc_section(gait: PeriodicGait, quick: bool) -> tuple[dict, dict[str, SimResult]]:
    p = BTSLIPParams(k=K_FDC)
    fdc = FDCParams()
    X0 = vlo_to_state(gait.S, p)
    runs = {
        "flat": {},
        "push": {"pushes": FDC_PUSHES},
        "rough": {"ground": RoughGround(h_max=0.02, x_start=1.0, x_end=12.0, seed=0)},
    }
    results: dict[str, SimResult] = {}
    out: dict = {"k": K_FDC, "params": asdict(fdc), "runs": {}}
    for name, kw in runs.items():
        res = run(p, FDCController(p, fdc), X0, t_end=20.0, max_step=0.01, **kw)
        results[name] = res
        late = res.X[res.t > 15.0]
        out["runs"][name] = {
            **run_summary(res),
            "pitch_range_deg": [
                float(np.degrees(res.X[:, 2].min())),
                float(np.degrees(res.X[:, 2].max())),
            ],
            "y_range": [float(res.X[:, 1].min()), float(res.X[:, 1].max())],
            "speed_last_5s": float(np.mean(late[:, 3])) if late.size else None,
        }
    seeds = list(range(1, 11)) if not quick else [1]
    rough_runs = [
        run(
            p,
            FDCController(p, fdc),
            X0,
            t_end=20.0,
            record=False,
            ground=RoughGround(h_max=0.02, x_start=1.0, x_end=12.0, seed=sd),
        )
        for sd in seeds
    ]
    offsets = np.arange(0.0, 0.41, 0.05) if not quick else np.array([0.2])
    push_runs = [
        run(
            p,
            FDCController(p, fdc),
            X0,
            t_end=20.0,
            record=False,
            pushes=[replace(ps, time=ps.time + dt) for ps in FDC_PUSHES],
        )
        for dt in offsets
    ]
    # which part of the push the gait cannot take: components and halved magnitudes
    comps = [(30.0, 0.0), (0.0, 100.0), (0.0, 50.0), (15.0, 50.0)] if not quick else []
    comp_out = []
    for fx, fy in comps:
        runs_ = [
            run(
                p,
                FDCController(p, fdc),
                X0,
                t_end=20.0,
                record=False,
                pushes=[replace(ps, time=ps.time + dt, force=(fx, fy)) for ps in FDC_PUSHES],
            )
            for dt in (0.0, 0.1, 0.2, 0.3)
        ]
        comp_out.append(
            {"force": [fx, fy], **_sweep_entry("offsets_s", [0.0, 0.1, 0.2, 0.3], runs_)}
        )
    out["push_component_sweep"] = comp_out
    out["rough_seed_sweep"] = _sweep_entry("seeds", seeds, rough_runs)
    out["push_phase_sweep"] = _sweep_entry("offsets_s", offsets.tolist(), push_runs)
    return out, results


def basin_section(
    gait: PeriodicGait,
    K: np.ndarray,
    K_fl: np.ndarray,
    ref: GaitReference,
    n: int,
    seed: int = 0,
) -> dict:
    """Share of perturbed VLO states from which each controller completes 20 steps, moving
    forward at >= 0.3 m/s over steps 10-20."""
    rng = np.random.default_rng(seed)
    dS = rng.uniform(-1.0, 1.0, size=(n, 5)) * np.asarray(BASIN_SCALE)
    p, pf = gait.params, BTSLIPParams(k=K_FDC)
    makers = {
        "vpp": lambda: (p, VPPController(p, gait.vpp)),
        "combined": lambda: (p, CombinedController(gait, K, ref, fl=FL_GAINS)),
        "combined_fl_map": lambda: (p, CombinedController(gait, K_fl, ref, fl=FL_GAINS)),
        "fdc": lambda: (pf, FDCController(pf, FDCParams())),
    }
    out: dict = {
        "n": n,
        "seed": seed,
        "half_widths": list(BASIN_SCALE),
        "share": {},
        "share_without_flight": {},
        "survived": {},
    }
    for name, mk in makers.items():
        ok: list[bool] = []
        no_fl: list[bool] = []
        for d in dS:
            S = gait.S + d
            pp, ctrl = mk()
            X0 = vlo_to_state(S, pp)
            if X0[1] - pp.r_h * math.sin(X0[2]) >= pp.L0:  # stance leg longer than L0: no VLO
                ok.append(False)
                no_fl.append(False)
                continue
            res = run(pp, ctrl, X0, t_end=30.0, stop="vlo", n_stop=20, record=False)
            v = res.vlo
            # 20 steps, and still moving forward over steps 10-20 (not hopping in place)
            fwd = len(v) >= 20 and bool((v[19].X[0] - v[9].X[0]) / (v[19].t - v[9].t) >= 0.3)
            ok.append(res.reason == "stop" and fwd)
            t10 = v[9].t if len(v) >= 10 else math.inf
            no_fl.append(ok[-1] and res.n_flights(after=t10) == 0)
        out["survived"][name] = ok
        out["share"][name] = float(np.mean(ok))
        out["share_without_flight"][name] = float(np.mean(no_fl))
    out["perturbations"] = dS.tolist()
    return out


# ----------------------------------------------------------------------------------------------
# figures


def _phase(ax_y, ax_p, res: SimResult, marks: Sequence[float], title: str) -> None:
    t, X = res.t, res.X
    edges = [-np.inf, *marks, np.inf]
    colors = ["tab:blue", "tab:green", "tab:red", "tab:purple"]
    for i in range(len(edges) - 1):
        sel = (t >= edges[i]) & (t <= edges[i + 1])
        lab = "before" if i == 0 else f"after t={marks[i - 1]:g} s"
        ax_y.plot(X[sel, 1], X[sel, 4], lw=0.8, color=colors[i % 4], label=lab)
        ax_p.plot(np.degrees(X[sel, 2]), np.degrees(X[sel, 5]), lw=0.8, color=colors[i % 4])
    ax_y.set(xlabel="y [m]", ylabel="ydot [m/s]", title=f"{title}: CoM height")
    ax_p.set(xlabel="phi [deg]", ylabel="phidot [deg/s]", title=f"{title}: trunk pitch")
    if res.fell:
        ax_y.plot(*res.X_end[[1, 4]], "kx", ms=8)
        ax_y.annotate(f"fall ({res.reason}) t={res.t_end:.2f} s", res.X_end[[1, 4]], fontsize=7)
    ax_y.legend(fontsize=7)


def make_figures(
    out_dir: Path,
    gait: PeriodicGait,
    gait_out: dict,
    scan: dict,
    push: dict,
    push_res: dict[str, SimResult],
    fdc_res: dict[str, SimResult],
    basin: dict,
) -> list[str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []

    def save(fig: Figure, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        files.append(str(out_dir / name))

    # eigenvalues
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.6)
    lam = np.array(gait_out["eigenvalues"])
    tl = np.array(THESIS_EIGENVALUES)
    ax.plot(tl[:, 0], tl[:, 1], "o", mfc="none", ms=10, label="thesis")
    ax.plot(lam[:, 0], lam[:, 1], "x", ms=8, label=f"this model (k={gait.params.k / 1e3:g} kN/m)")
    ax.set(aspect="equal", xlabel="Re", ylabel="Im", title="Return-map eigenvalues at VLO")
    ax.legend(fontsize=8)
    save(fig, "eigenvalues.png")

    # periodic gait
    p = gait.params
    res = periodic_step(gait, rtol=1e-10, atol=1e-12, max_step=0.002)
    fig, axs = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
    axs[0].plot(res.t, res.X[:, 1])
    axs[0].set(ylabel="y [m]", title="Periodic VPP gait, one step VLO -> VLO")
    axs[1].plot(res.t, np.degrees(res.X[:, 2]))
    axs[1].set(ylabel="phi [deg]")
    ctrl = VPPController(p, gait.vpp)
    fy = np.zeros((res.t.size, 2))
    for n, (X, sg) in enumerate(zip(res.X, res.seg, strict=True)):
        st = res.stance_sets[sg]
        geoms = [leg_geometry(X, xf, yf, p.r_h) for _, xf, yf in st]
        for (leg, _, _), g, (f_s, tau) in zip(st, geoms, ctrl.leg_forces(X, geoms), strict=True):
            fy[n, leg] = f_s * g[2] - tau / g[0] * g[1]
    axs[2].plot(res.t, fy[:, 0], label="leg 0")
    axs[2].plot(res.t, fy[:, 1], label="leg 1")
    axs[2].plot(res.t, fy.sum(1), "k--", lw=0.8, label="sum")
    axs[2].set(ylabel="vertical GRF [N]", xlabel="t [s]")
    axs[2].legend(fontsize=7)
    save(fig, "periodic_gait.png")

    # stability scan
    grid = np.array(scan["max_nontrivial_abs_eig"], float)
    fig, ax = plt.subplots(figsize=(6, 4))
    ks, vs = np.array(scan["k"]) / 1e3, np.array(scan["vlo_speed"])
    im = ax.pcolormesh(
        vs, ks, np.minimum(grid, 1.5), shading="nearest", cmap="coolwarm", vmin=0.5, vmax=1.5
    )
    stable = grid < 1
    for i in range(len(ks)):
        for j in range(len(vs)):
            if stable[i, j]:
                ax.plot(vs[j], ks[i], "k.", ms=4)
    ax.plot(V_NOMINAL, p.k / 1e3, "k*", ms=12, label="chosen gait")
    fig.colorbar(im, ax=ax, label="max non-trivial |lambda| (clipped 1.5)")
    ax.set(
        xlabel="VLO speed [m/s]",
        ylabel="k [kN/m]",
        title="VPP gait stability (dots: stable; blank: no gait)",
    )
    ax.legend(fontsize=8)
    save(fig, "stability_scan.png")

    # pushes: phase portraits
    fig, axs = plt.subplots(3, 2, figsize=(9, 10))
    marks = [ps.time for ps in VPP_PUSHES]
    _phase(axs[0, 0], axs[0, 1], push_res["vpp"], marks, "VPP")
    _phase(axs[1, 0], axs[1, 1], push_res["combined"], marks, "combined (thesis K)")
    _phase(axs[2, 0], axs[2, 1], push_res["combined_fl_map"], marks, "combined (K on FL map)")
    save(fig, "push_phase_portraits.png")

    # combined controller on rough ground (thesis Fig. "height_change")
    fig, axs = plt.subplots(2, 2, figsize=(9, 7))
    for row, name in enumerate(("rough_vpp", "rough_combined")):
        res = push_res[name]
        past = res.X[:, 0] >= ROUGH_X_END_COMBINED
        t_off = float(res.t[np.argmax(past)]) if past.any() else 20.0
        label = "VPP" if name == "rough_vpp" else "combined (thesis K)"
        _phase(axs[row, 0], axs[row, 1], res, [t_off], f"{label}, rough 2 cm")
    save(fig, "rough_combined_phase_portraits.png")

    # VLO error per stride
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name, res in push_res.items():
        if name.startswith("rough_"):
            continue
        e = vlo_errors(res, gait.S)
        if e:
            ax.semilogy(
                [x[0] for x in e],
                [max(x[1], 1e-9) for x in e],
                ".-",
                ms=3,
                lw=0.8,
                label=f"{name}{' (fell)' if res.fell else ''}",
            )
    for m in marks:
        ax.axvline(m, color="k", ls="--", lw=0.6)
    ax.set(xlabel="t [s]", ylabel="max |S - S*| at VLO", title="VLO error per stride")
    ax.legend(fontsize=7)
    save(fig, "push_vlo_error.png")

    # FL output errors and stiffness of the combined run
    res = push_res["combined"]
    ref: GaitReference = push["_ref"]
    comb = CombinedController(gait, push["_K"], ref, fl=FL_GAINS)
    vl = list(res.vlo)
    h1, h2, kk = (
        np.full(res.t.size, np.nan),
        np.full(res.t.size, np.nan),
        np.full((res.t.size, 2), np.nan),
    )
    for n, (tt, X, sg) in enumerate(zip(res.t, res.X, res.seg, strict=True)):
        while vl and vl[0].t <= tt:
            comb.on_vlo(vl.pop(0).X)
        st = res.stance_sets[sg]
        s = X[0] - comb.x_ref
        h1[n] = X[1] - ref.y(s)[0]
        if len(st) == 2:
            h2[n] = X[3] - ref.xd(s)[0]
        geoms = [leg_geometry(X, xf, yf, p.r_h) for _, xf, yf in st]
        for (leg, _, _), kv in zip(st, comb.stiffness(X, geoms), strict=True):
            kk[n, leg] = kv
    fig, axs = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    axs[0].plot(res.t, h1 * 100, lw=0.7)
    axs[0].set(ylabel="h1 = y - ybar [cm]", title="Combined controller under the pushes")
    axs[1].plot(res.t, h2, lw=0.7)
    axs[1].set(ylabel="h2 = xdot - xdotbar [m/s] (DS)")
    axs[2].plot(res.t, kk[:, 0] / 1e3, lw=0.7, label="leg 0")
    axs[2].plot(res.t, kk[:, 1] / 1e3, lw=0.7, label="leg 1")
    axs[2].set(ylabel="k_i [kN/m]", xlabel="t [s]")
    axs[2].legend(fontsize=7)
    for a in axs:
        for m in marks:
            a.axvline(m, color="k", ls="--", lw=0.6)
    save(fig, "combined_errors.png")

    # FDC phase portraits
    fig, axs = plt.subplots(2, 2, figsize=(9, 7))
    _phase(axs[0, 0], axs[0, 1], fdc_res["push"], [ps.time for ps in FDC_PUSHES], "FDC push")
    rough = fdc_res["rough"]
    x_end = 12.0
    t_off = float(rough.t[np.argmax(rough.X[:, 0] >= x_end)]) if rough.X[-1, 0] >= x_end else 20.0
    _phase(axs[1, 0], axs[1, 1], rough, [t_off], "FDC rough 2 cm")
    save(fig, "fdc_phase_portraits.png")

    # basin
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    names = list(basin["share"])
    xs = np.arange(len(names))
    ax.bar(xs - 0.2, [100 * basin["share"][k] for k in names], 0.4, label="20 steps")
    ax.bar(
        xs + 0.2,
        [100 * basin["share_without_flight"][k] for k in names],
        0.4,
        label="20 steps, no flight in steps 10-20",
    )
    ax.set_xticks(xs, names, fontsize=8)
    ax.legend(fontsize=7)
    ax.set(
        ylabel="% of perturbed VLO states",
        title=f"Basin sample (n={basin['n']}, seed {basin['seed']})",
        ylim=(0, 100),
    )
    save(fig, "basin.png")
    return files


# ----------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("docs/figures/template"),
        help="figure directory (default docs/figures/template)",
    )
    ap.add_argument("--quick", action="store_true", help="reduced scans and samples (tests)")
    ap.add_argument(
        "--basin-n", type=int, default=None, help="basin sample size (default 60, quick 6)"
    )
    args = ap.parse_args(argv)
    n_basin = args.basin_n if args.basin_n is not None else (6 if args.quick else 60)
    if n_basin < 1:
        raise ValueError(f"--basin-n must be >= 1, got {n_basin}")

    t_start = time.perf_counter()
    params = BTSLIPParams(k=K_NOMINAL)
    vpp = VPPParams()
    gait, gait_out = gait_section(params, vpp)
    if args.quick:
        ks, vs = [17000.0, 18000.0], [1.16, 1.20]
    else:
        ks = [14000.0, 15000.0, 16000.0, 17000.0, 18000.0, 19000.0, 20000.0, 21000.0]
        vs = [1.10, 1.12, 1.14, 1.16, 1.18, 1.20, 1.22, 1.24, 1.26]
    scan = stability_scan(ks, vs, vpp)
    push, push_res = push_section(gait, args.quick)
    fdc, fdc_res = fdc_section(gait, args.quick)
    basin = basin_section(gait, push["_K"], push["_K_fl"], push["_ref"], n_basin)
    figures = make_figures(args.out, gait, gait_out, scan, push, push_res, fdc_res, basin)

    result = {
        **{k: v for k, v in gait_out.items()},
        "stability_scan": scan,
        "dlqr": {
            k: push[k]
            for k in (
                "K_fl_map",
                "spectral_radius_fl_map_open",
                "spectral_radius_fl_map_with_K",
                "spectral_radius_fl_map_with_K_fl_map",
                "K",
                "spectral_radius_open",
                "spectral_radius_closed",
                "dlqr_weights",
                "fl_gains",
            )
        },
        "push": {
            "runs": push["runs"],
            "push_phase_sweep": push["push_phase_sweep"],
            "rough": push["rough"],
        },
        "vpp_push_survived": push["runs"]["vpp"]["survived"],
        "combined_push_survived": push["runs"]["combined"]["survived"],
        "combined_rough_survived": bool(push["rough"]["combined"]["survived"][0]),
        "vpp_rough_survived": bool(push["rough"]["vpp"]["survived"][0]),
        "fdc": fdc,
        "fdc_push_survived": fdc["runs"]["push"]["survived"],
        "fdc_rough_survived": fdc["runs"]["rough"]["survived"],
        "fdc_push_no_fall": fdc["runs"]["push"]["no_fall"],
        "fdc_rough_no_fall": fdc["runs"]["rough"]["no_fall"],
        "basin": {
            k: basin[k] for k in ("n", "seed", "half_widths", "share", "share_without_flight")
        },
        "figures": figures,
        "quick": args.quick,
        "runtime_s": time.perf_counter() - t_start,
    }
    if args.json:
        json.dump(result, sys.stdout, indent=1, default=float)
        print()
    else:
        print_table(result)
    return 0


def print_table(r: dict) -> None:
    fp = r["fixed_point"]
    print("BTSLIP template analysis (thesis chapter 2)")
    print(
        f"  k = {r['k'] / 1e3:g} kN/m, alpha0 = {r['alpha0_deg']} deg, r_VPP = {r['r_vpp']} m, "
        f"gamma = {r['gamma']}"
    )
    print(
        f"  fixed point at VLO: y = {fp['y']:.5f} m, phi = {math.degrees(fp['phi']):.3f} deg, "
        f"xdot = {fp['xdot']:.4f} m/s, ydot = {fp['ydot']:.1e}, phidot = {fp['phidot']:.4f} rad/s"
    )
    print(
        f"  |P(S*) - S*| = {r['fixed_point_residual']:.2e}; step {r['step_time']:.4f} s "
        f"(double support {r['double_support_time']:.4f} s), step length {r['step_length']:.4f} m, "
        f"mean speed {r['mean_speed']:.4f} m/s"
    )
    print("  eigenvalues (this model | nearest thesis value):")
    thesis = [complex(*z) for z in r["thesis_eigenvalues"]]
    for re, im in r["eigenvalues"]:
        tz = min(thesis, key=lambda z: abs(z - complex(re, im)))
        print(
            f"    {re:+.4f} {im:+.4f}i  |z|={math.hypot(re, im):.4f}   |   "
            f"{tz.real:+.4f} {tz.imag:+.4f}i  |z|={abs(tz):.4f}"
        )
    print(f"  trivial eigenvalue: |lambda - 1| = {r['trivial_eigenvalue_minus_1']:.1e}")
    sc = r["stability_scan"]
    grid = np.array(sc["max_nontrivial_abs_eig"], float)
    print("  stability scan, max non-trivial |lambda| (rows k kN/m, columns VLO speed m/s):")
    print("    k \\ v " + " ".join(f"{v:6.3f}" for v in sc["vlo_speed"]))
    for k, row in zip(sc["k"], grid, strict=True):
        print(
            f"    {k / 1e3:6.1f} " + " ".join("   -  " if np.isnan(x) else f"{x:6.3f}" for x in row)
        )
    d = r["dlqr"]
    print(
        f"  DLQR (thesis design, on the plain VPP map): spectral radius J_S "
        f"{d['spectral_radius_open']:.4f} -> J_S - J_delta K {d['spectral_radius_closed']:.4f}"
    )
    print(
        f"  return map with the FL stiffness active: spectral radius "
        f"{d['spectral_radius_fl_map_open']:.4f}; with the thesis K "
        f"{d['spectral_radius_fl_map_with_K']:.4f}; with K designed on this map "
        f"{d['spectral_radius_fl_map_with_K_fl_map']:.4f} ('combined_fl_map')"
    )
    print("  push (-100, 300) N, 0.2 s at t = 5 s and 10 s, 20 s run:")
    for name, run_ in r["push"]["runs"].items():
        errs = " ".join(
            f"t0={pp['t0']:g}: max {pp['max_vlo_error']:.3f} last {pp['last_stride_error']:.3f}"
            if pp["max_vlo_error"] is not None
            else f"t0={pp['t0']:g}: -"
            for pp in run_["after_push"]
        )
        print(
            f"    {name:10s} survived={run_['survived']!s:5s} end {run_['t_end']:5.2f} s "
            f"({run_['reason']}), flights {run_['n_flights']}; VLO error in 5 s after push: {errs}"
        )
    for name, sw in r["push"]["push_phase_sweep"].items():
        print(
            f"    push-phase sweep {name}: {sum(sw['survived'])}/{len(sw['survived'])} "
            f"offsets survived, {sum(sw['walking_without_flight'])} without flight at the end "
            f"(offsets {', '.join(f'{o:.2f}' for o in sw['offsets_s'])} s)"
        )
    rough = r["push"]["rough"]
    print(
        f"  rough ground <= {100 * rough['h_max']:g} cm on x in {rough['x_range']} m, seeds "
        f"{rough['seeds']}: "
        + ", ".join(
            f"{k} {sum(rough[k]['survived'])}/{len(rough[k]['survived'])}"
            for k in ("vpp", "combined", "combined_fl_map")
            if k in rough
        )
        + " keep walking 20 s"
    )
    f = r["fdc"]
    print(
        f"  FDC + VBLA (k = {f['k'] / 1e3:g} kN/m, c = {f['params']['c']}, d = {f['params']['d']}, "
        f"mu = {f['params']['mu_vbla']}):"
    )
    for name, run_ in f["runs"].items():
        print(
            f"    {name:6s} survived={run_['survived']!s:5s} no fall={run_['no_fall']!s:5s} "
            f"walking without flight={run_['walking_without_flight']!s:5s} "
            f"(flights {run_['n_flights']}) end {run_['t_end']:5.2f} s "
            f"pitch [{run_['pitch_range_deg'][0]:.2f}, {run_['pitch_range_deg'][1]:.2f}] deg, "
            f"y [{run_['y_range'][0]:.3f}, {run_['y_range'][1]:.3f}] m, "
            f"mean speed 15-20 s {run_['speed_last_5s']:.3f} m/s"
        )
    rs, ps = f["rough_seed_sweep"], f["push_phase_sweep"]
    print(
        f"    rough seeds {sum(rs['survived'])}/{len(rs['survived'])} survived "
        f"({sum(rs['walking_without_flight'])} without flight), push-phase offsets "
        f"{sum(ps['survived'])}/{len(ps['survived'])} ({sum(ps['walking_without_flight'])})"
    )
    for c in f["push_component_sweep"]:
        print(
            f"    push {c['force']} N: {sum(c['survived'])}/{len(c['survived'])} offsets keep "
            f"walking (offsets {c['offsets_s']} s)"
        )
    b = r["basin"]
    print(
        f"  basin (n = {b['n']}, box half-widths {b['half_widths']}): "
        + ", ".join(f"{k} {100 * v:.0f} %" for k, v in b["share"].items())
        + " walk 20 steps; without flight in steps 10-20: "
        + ", ".join(f"{k} {100 * v:.0f} %" for k, v in b["share_without_flight"].items())
    )
    print(
        f"  flags: vpp_push_survived={r['vpp_push_survived']}, "
        f"combined_push_survived={r['combined_push_survived']}, "
        f"fdc_push_survived={r['fdc_push_survived']}, fdc_rough_survived={r['fdc_rough_survived']}"
    )
    print(f"  figures: {len(r['figures'])} PNG in {Path(r['figures'][0]).parent}")
    print(f"  runtime {r['runtime_s']:.1f} s")


if __name__ == "__main__":
    raise SystemExit(main())
