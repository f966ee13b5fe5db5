"""Thesis load case 2.1: flexible DTU 10 MW, 8 m/s, shear 0.2, Mann turbulence, seeds in one vmap.

    python experiments/002_load_case_2_1.py [--json FILE] [--seeds 6] [--duration 1000]
        [--discard 400] [--dt 0.05] [--nx 8192] [--nyz 32] [--fig FILE] [--grad-duration S]
        [--devices N] [--box-dtype float32|float64] [--no-ynn] [--tower-shadow none|potential]
        [--dtype float64|float32] [--induction thesis|hawc2|hawc2_yaw] [--inflow-model blade|grid]
        [--mann-L 33.6] [--alpha-eps 0.124] [--high-freq-comp]

Time step: 0.05 s by default (case 2.0's own default is 0.02 s). The DELs are converged there: the
6 × 1000 s batch at dt = 0.01, 0.02, 0.04 and 0.05 s gives every DEL of this script (blade-root
flapwise and edgewise M_eq, their 1-Hz m = 10 DELs, the shaft and tower-top 1-Hz m = 4 DELs) within
0.33 % of the dt = 0.01 s run at 0.05 s (within 0.05 % at 0.02 s), against the 10 % that the
comparison with HAWC2 asks for. The boxes resolve 0.12 s in time (dx/u); the model's highest modes
(tower yaw 3.1 Hz, collective edge 2.6 Hz: experiments/results/campbell_dtu10mw.json) take 6.5 and
7.6 steps per period, where RK4 adds ≈ 0.5 and 0.25 % of critical damping (6e-5 at 0.02 s); the
same DOFs are active at every step tried (only the rigid tower-top tilt spring is locked).
tests/test_time_step_convergence.py checks the convergence on a short run, and the runs are in
experiments/results/README.md. ``--dt 0.02`` gives the case's default step.

Boxes: harpy_jax.wind.mann with the thesis's parameters (L = 33.6 m, Γ = 3.9, αε^{2/3} = 0.124),
nx × nyz × nyz points, dx = u·T/nx, dy = dz = 6 m (a 186 m square over the 178 m rotor), one
jax.random key per seed. ``--mann-L``, ``--alpha-eps`` and ``--high-freq-comp`` change them: the
thesis's ``WT_general_properties.xlsx`` also lists HAWC2's generator (sheet ``mann_turb_x64``: L = 29.4 m,
αε^{2/3} = 0.247799, Γ = 3.9, high-frequency compensation on), whose boxes give the flapwise M_eq 7.9 %
below HAWC2's (experiments/results/README.md); the default stays the thesis's stated set. The
JSON's ``"mann"`` records the parameters and each box's σ_u. The simulation is thesis case 2.0 (flexible, tilt 5°, cone 2.5°,
shear 0.2, Ω = 0.673 rad/s) with its steady wind replaced by
:class:`harpy_jax.wind.TurbulentWind`; ``harpy_jax.sim.simulate.run`` is vmapped over the boxes
and run in one call (:func:`harpy_jax.sim.simulate.batch_runner`; ``--devices N``: the seeds split
over N host devices, one part per core). DELs over the last ``duration − discard`` s: blade-root moments with the
thesis's table-58 convention (SWT amplitudes, m = 10, N_ref = 1e5; harpy_jax.fatigue), pooled
over the seeds (blade 1, the thesis's blade 0), and per seed; 1-Hz DELs (m = 4) of the
shaft torque and the tower-top tilt and yaw moments; wall and compile time, peak memory
(getrusage maxrss). The boxes are kept in float32 (``--box-dtype``, default float32), the dtype
:func:`~harpy_jax.wind.mann.mann_box` makes them in and the box files store: the interpolation
reads the float32 values and works in float64, so the loads are those of the same boxes upcast
to float64, bit for bit (checked on the 2 × 200 s run), with half the box memory and a
faster step on the loaded machine (benchmarks/results/README.md). Thesis (HAWC2) M_y,eq = 8.073e6 N m. ``--grad-duration S``: also
d(M_y,eq)/d(chord scale) by jax.jvp against a central difference with the cycles held fixed,
on one seed of S seconds (:func:`chord_gradient`, also used by tests/test_fatigue.py).
``--tower-shadow potential``: the turbulent wind with the tower's potential flow added
(:class:`harpy_jax.wind.TowerShadow`, the radius table of the htc's ``tower_shadow_potential_2``:
4.15 m at the base, 2.75 m at 115.63 m), as HAWC2's DLB master file has it on
(``tower_shadow_method 3``); the step-wind htc files the turbine is converted from have it off
(``0``), and the thesis does not say which its HAWC2 run of case 2.1 used. Default ``none``.

Channel names: harpy_jax.sim's root_mx is the moment about x4 (flapwise bending), root_my
about y4 (edgewise), see harpy_jax.sim.simulate.CHANNELS. Both are the structural (internal)
root moments, aerodynamic + gravity + inertial loads by force summation
(harpy_jax.sim.model.blade_root_moments), as HAWC2's MomentMx/My Mbdy:blade1 nodenr:1; the
aerodynamic parts alone (root_mx_aero, root_my_aero, what this experiment reported before) are
reported too (``*_aero_*`` keys). The thesis's M_y of table 58 is the flapwise moment (ch. 5.2.2:
its M_x is the edgewise one, which "fluctuates more" with the low edgewise aerodynamic damping,
and the flapwise direction has the aerodynamic dissipation), so ``root_My_eq_Nm`` is our root_mx;
both are reported, labelled. The thesis gives no HAWC2 equivalent load for the edgewise moment
(table 58 has M_y only), so the edgewise figure has no reference.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from harpy_jax import fatigue  # noqa: E402
from harpy_jax.sim.simulate import batch_runner  # noqa: E402
from harpy_jax.wind import TowerShadow, TurbulentWind, WindBox  # noqa: E402
from harpy_jax.wind.mann import mann_box  # noqa: E402

THESIS_MY_EQ = 8.073e6  # thesis table 58, HAWC2
THESIS_RECORD_S = 6 * 600.0  # thesis ch. 5.2.2: 6 seeds × the last 600 s of 1000 s
CHANNELS = ("root_mx", "root_my", "root_mx_aero", "root_my_aero", "shaft_torque", "tilt_moment", "yaw_moment")


def setup(duration: float, dt: float, rigid: bool, n_sections: int | None = None, tower_shadow: str = "none",
          damping_ratio: float = 0.005, induction: str = "thesis", inflow_model: str = "blade"):
    """Thesis case 2.0 (flexible unless ``rigid``) on the DTU 10 MW: (turbine, case, model, op);
    ``tower_shadow``: the case's ``[wind] tower_shadow``; ``damping_ratio``: its ``[structure]
    damping_ratio``; ``induction``, ``inflow_model``: its ``[aero]`` options."""
    from harpy_jax import load_turbine
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.simulate import build, with_sections

    case = thesis_case("2.0", duration=duration, dt=dt, flexible=not rigid, tower_shadow=tower_shadow,
                       damping_ratio=damping_ratio, induction=induction, inflow_model=inflow_model)
    turbine = load_turbine(case.turbine)
    if n_sections is not None:
        turbine = with_sections(turbine, n_sections)
    model, op = build(turbine, case)
    return turbine, case, model, op


def make_runner(model, op, n_steps: int, dx: float, dyz: float, u: float, hub_h: float):
    """``one(uvw, chord_scale) -> {channel: (steps, ...)}``: the case with its steady wind
    replaced by a :class:`TurbulentWind` of the box ``uvw`` (3, nx, ny, nz) (inside the case's
    :class:`~harpy_jax.wind.TowerShadow` when it has one), and the blade chord
    scaled by ``chord_scale``. The scale is applied to the built model's ``turbine.planform.chord``
    with ``eqx.tree_at``: :func:`harpy_jax.sim.simulate.build` stores the turbine in the model
    as given and derives nothing from the chord (the flexible kinematics come from the
    structure), so this equals scaling the turbine's planform before building."""
    from harpy_jax.sim.model import initial_state
    from harpy_jax.sim.simulate import run

    def one(uvw, chord_scale):
        m = eqx.tree_at(lambda x: x.turbine.planform.chord, model,
                        model.turbine.planform.chord * chord_scale)
        wind = TurbulentWind(box=WindBox(uvw=uvw, dx=dx, dy=dyz, dz=dyz), speed=jnp.asarray(u),
                             hub_height=jnp.asarray(hub_h), exponent=jnp.asarray(0.2))
        if isinstance(op.wind, TowerShadow):
            o = eqx.tree_at(lambda x: x.wind.wind, op, wind)
        else:
            o = eqx.tree_at(lambda x: x.wind, op, wind)
        s0 = initial_state(m, o)
        _, outs, _ = run(m, s0, o, n_steps)
        return {k: outs[k] for k in CHANNELS}

    return one


def tensile(x):
    """SWT (5.8) needs the tensile side: the sign that makes the mean positive (harpy_jax.sim's
    flapwise root_mx is negative under thrust)."""
    return x * np.sign(np.mean(x))


def chord_gradient(one, uvw, keep: int, h: float = 1e-4):
    """d(M_y,eq)/d(chord scale) at scale 1 (blade 1 flapwise root moment, thesis table-58 DEL) by
    forward-mode AD (jax.jvp) and by a central difference ±h with the rainflow cycles of the
    nominal signal held fixed. Returns a dict with both and their relative difference."""
    sig = lambda s: one(uvw, s)["root_mx"][keep:, 0]  # noqa: E731
    f = jax.jit(lambda s: jax.jvp(sig, (s,), (jnp.ones_like(s),)))
    x0, dx0 = f(jnp.asarray(1.0))
    sign = float(np.sign(np.mean(np.asarray(x0))))
    cyc = fatigue.rainflow_cycles(sign * np.asarray(x0))
    eq = lambda x: fatigue.thesis_equivalent_moment(sign * x, cyc)  # noqa: E731
    m0, dm = jax.jvp(eq, (x0,), (dx0,))
    mp = float(eq(f(jnp.asarray(1.0 + h))[0]))  # the primal of the same compiled jvp
    mm = float(eq(f(jnp.asarray(1.0 - h))[0]))
    fd = (mp - mm) / (2 * h)
    return {"My_eq_Nm": float(m0), "dMy_eq_dchord_scale_ad": float(dm),
            "dMy_eq_dchord_scale_fd": fd, "fd_step": h,
            "rel_diff": abs(float(dm) - fd) / abs(fd), "cycles": int(len(cyc.count))}


def peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--fig", type=Path, default=None)
    p.add_argument("--seeds", type=int, default=6)
    p.add_argument("--duration", type=float, default=1000.0)
    p.add_argument("--discard", type=float, default=400.0)
    p.add_argument("--dt", type=float, default=0.05,
                   help="time step [s] (converged for the DELs at 0.05: see the module docstring)")
    p.add_argument("--nx", type=int, default=8192)
    p.add_argument("--nyz", type=int, default=32)
    p.add_argument("--rigid", action="store_true", help="rigid structure (smoke tests)")
    p.add_argument("--devices", type=int, default=1,
                   help="split the seeds over this many host devices (cores); 1: one vmapped computation")
    p.add_argument("--box-dtype", choices=("float32", "float64"), default="float32",
                   help="dtype the Mann boxes are kept in (mann_box makes float32; float64 doubles "
                        "the memory for the same loads)")
    p.add_argument("--no-ynn", action="store_true",
                   help="keep XLA's CPU backend from using YNNPACK kernels (harpy_jax.sim.simulate."
                        "no_ynn_fusions: faster for vmapped batches, same results to round-off)")
    p.add_argument("--damping-ratio", type=float, default=0.005,
                   help="modal structural damping ratio of the flexible DOFs (the thesis's runs: 0)")
    p.add_argument("--tower-shadow", choices=("none", "potential"), default="none",
                   help="the tower's potential flow added to the turbulent wind (default none)")
    p.add_argument("--mann-L", type=float, default=33.6,
                   help="Mann length scale L [m] (default the thesis's 33.6, eq. 5.2)")
    p.add_argument("--alpha-eps", type=float, default=0.124,
                   help="Mann αε^{2/3} [m^{4/3}/s²] (default the thesis's 0.124, eq. 5.4)")
    p.add_argument("--high-freq-comp", action="store_true",
                   help="Mann's high-frequency compensation in the boxes (default off)")
    p.add_argument("--induction", choices=("thesis", "hawc2", "hawc2_yaw"), default="thesis",
                   help="the quasi-steady induction (the case's [aero] induction; default the thesis's)")
    p.add_argument("--inflow-model", choices=("blade", "grid"), default="blade",
                   help="dynamic inflow following the blades (the thesis) or on a fixed polar grid (HAWC2)")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="the simulation's floating-point type (float32: jax_enable_x64 off; the "
                        "boxes then float32 too)")
    p.add_argument("--grad-duration", type=float, default=0.0,
                   help="also d(M_y,eq)/d(chord scale), AD vs FD, on one seed of this length "
                        "[s] (0: skip); first half discarded")
    a = p.parse_args(argv)
    if a.dtype == "float32":
        jax.config.update("jax_enable_x64", False)  # before the turbine is loaded
        a.box_dtype = "float32"
    if a.devices > 1:
        from harpy_jax.sim.simulate import host_devices

        host_devices(a.devices)  # before the first computation
    if a.no_ynn:
        from harpy_jax.sim.simulate import no_ynn_fusions

        no_ynn_fusions()  # before the first computation

    u = 8.0
    turbine, case, model, op = setup(a.duration, a.dt, a.rigid, tower_shadow=a.tower_shadow,
                                        damping_ratio=a.damping_ratio, induction=a.induction,
                                        inflow_model=a.inflow_model)
    hub_h = float(turbine.rotor.hub_height)
    dx = u * a.duration / a.nx
    dyz = 6.0
    grid = dict(nx=a.nx, ny=a.nyz, nz=a.nyz, dx=dx, dy=dyz, dz=dyz, L=a.mann_L, gamma=3.9,
                high_freq_comp=a.high_freq_comp)
    t0 = time.perf_counter()
    keys = jax.random.split(jax.random.key(21), a.seeds)
    boxes = jnp.stack([mann_box(k, a.alpha_eps, **grid) for k in keys]).astype(a.box_dtype)
    boxes.block_until_ready()
    box_s = time.perf_counter() - t0
    # σ_u of each box over all its points, box by box (before the run: no copy of the whole batch at its peak)
    sigma_u = [float(np.std(np.asarray(boxes[i, 0]), dtype=np.float64)) for i in range(a.seeds)]

    one = make_runner(model, op, case.n_steps, dx, dyz, u, hub_h)
    f = batch_runner(lambda scale, b: one(b, scale), devices=a.devices)
    t0 = time.perf_counter()
    compiled = f.compile(jnp.asarray(1.0), boxes)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    outs = jax.block_until_ready(compiled(jnp.asarray(1.0), boxes))  # (seeds, steps, ...)
    wall_s = time.perf_counter() - t0
    rss = peak_rss_mb()

    keep = int(round(a.discard / a.dt))
    used = a.duration - a.discard
    sig = {k: np.asarray(v)[:, keep:] for k, v in outs.items()}
    mx, my = tensile(sig["root_mx"]), tensile(sig["root_my"])
    res, per_seed = {}, [{} for _ in range(a.seeds)]
    for name, x in (("root_mx", mx), ("root_my", my), ("root_mx_aero", tensile(sig["root_mx_aero"])),
                    ("root_my_aero", tensile(sig["root_my_aero"]))):
        sigs = [x[s, :, 0] for s in range(a.seeds)]  # blade 1 (thesis: blade 0), all seeds
        cyc = fatigue.stack_cycles([fatigue.rainflow_cycles(v) for v in sigs])
        res[name] = float(fatigue.thesis_equivalent_moment(np.stack(sigs), cyc))
        res[name + "_del1hz_m10"] = float(fatigue.del_1hz(np.stack(sigs), cyc, 10.0,
                                                          used * a.seeds))
        for s in range(a.seeds):
            c1 = fatigue.rainflow_cycles(sigs[s])
            per_seed[s][name + "_eq_Nm"] = float(fatigue.thesis_equivalent_moment(sigs[s], c1))
    for name in ("shaft_torque", "tilt_moment", "yaw_moment"):  # 1-Hz DELs, m = 4
        sigs = [sig[name][s] for s in range(a.seeds)]
        cyc = fatigue.stack_cycles([fatigue.rainflow_cycles(v) for v in sigs])
        res[name] = float(fatigue.del_1hz(np.stack(sigs), cyc, 4.0, used * a.seeds))
        for s in range(a.seeds):
            c1 = fatigue.rainflow_cycles(sigs[s])
            per_seed[s][name + "_del1hz_m4"] = float(fatigue.del_1hz(sigs[s], c1, 4.0, used))
    out = {
        "seeds": a.seeds, "duration_s": a.duration, "used_s": used,
        "dt": a.dt, "flexible": not a.rigid, "box": [a.nx, a.nyz, a.nyz, dx, dyz, dyz],
        # blade 1 pooled over the seeds (eq. 5.9 over all cycles), as the thesis's blade 0.
        # The thesis's M_y is the flapwise moment (its M_x, edgewise, "fluctuates more"),
        # which is harpy_jax.sim's root_mx.
        "root_My_eq_Nm": res["root_mx"], "root_Mx_eq_Nm": res["root_my"],
        "root_flap_eq_Nm": res["root_mx"], "root_edge_eq_Nm": res["root_my"],
        # the aerodynamic parts alone (no gravity, no inertia), as reported before the structural
        # root moments
        "root_My_eq_aero_Nm": res["root_mx_aero"], "root_Mx_eq_aero_Nm": res["root_my_aero"],
        "thesis_hawc2_My_eq_Nm": THESIS_MY_EQ,
        # eq. 5.9 divides by a fixed N_B = 1e5, so M_eq grows with the record as (cycles)^(1/m):
        # a shorter or smaller batch than the thesis's 6 × 600 s reads low. For short checks only,
        # the same statistics scaled to 3600 s of record (an estimate, not a measurement).
        "record_scale_to_thesis": (THESIS_RECORD_S / (used * a.seeds)) ** (1.0 / 10.0),
        "root_My_eq_scaled_to_thesis_record_Nm": res["root_mx"] * (THESIS_RECORD_S / (used * a.seeds)) ** 0.1,
        "root_Mx_eq_scaled_to_thesis_record_Nm": res["root_my"] * (THESIS_RECORD_S / (used * a.seeds)) ** 0.1,
        "My_eq_rel_diff_vs_hawc2": res["root_mx"] / THESIS_MY_EQ - 1.0,
        "root_flap_del1hz_m10_Nm": res["root_mx_del1hz_m10"],
        "root_edge_del1hz_m10_Nm": res["root_my_del1hz_m10"],
        "root_moments": "structural: aerodynamic + gravity + inertial (harpy_jax.sim.model."
                        "blade_root_moments); *_aero_* the aerodynamic part alone",
        "shaft_torque_del1hz_m4_Nm": res["shaft_torque"],
        "tower_top_tilt_del1hz_m4_Nm": res["tilt_moment"],
        "tower_top_yaw_del1hz_m4_Nm": res["yaw_moment"],
        "note_tower_shaft": "aerodynamic moments (harpy_jax.sim channels shaft_torque, "
                            "tilt_moment, yaw_moment): no gravity or inertia of the rotor",
        "means_Nm": {k: float(np.mean(v)) for k, v in sig.items()},
        "per_seed": per_seed, "wall_s": wall_s, "compile_s": compile_s, "box_gen_s": box_s,
        "realtime_factor": a.seeds * a.duration / wall_s, "peak_rss_MB": rss, "devices": a.devices, "no_ynn_fusions": "xla_cpu_experimental_ynn_fusion_type" in os.environ.get("XLA_FLAGS", ""),
        "box_dtype": a.box_dtype, "tower_shadow": a.tower_shadow, "damping_ratio": a.damping_ratio,
        "induction": a.induction, "inflow_model": a.inflow_model,
        "mann": {"L": a.mann_L, "alpha_eps": a.alpha_eps, "gamma": 3.9, "high_freq_comp": a.high_freq_comp,
                 "sigma_u_boxes": sigma_u},
        "dtype": a.dtype,
        "backend": jax.default_backend(),
    }
    if a.grad_duration > 0:
        _, gcase, gmodel, gop = setup(a.grad_duration, a.dt, a.rigid, tower_shadow=a.tower_shadow,
                                     damping_ratio=a.damping_ratio, induction=a.induction,
                                     inflow_model=a.inflow_model)
        gnx = 1024
        gdx = u * a.grad_duration / gnx
        gbox = mann_box(keys[0], a.alpha_eps, **dict(grid, nx=gnx, dx=gdx)).astype(a.box_dtype)
        t0 = time.perf_counter()
        g = chord_gradient(make_runner(gmodel, gop, gcase.n_steps, gdx, dyz, u, hub_h), gbox,
                           keep=gcase.n_steps // 2)
        g["wall_s"] = time.perf_counter() - t0
        g["duration_s"] = a.grad_duration
        out["chord_gradient"] = g
    print(json.dumps(out, indent=1))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    if a.fig:
        figure(a, sig, mx, my, keep)
    return 0


def figure(a, sig, mx, my, keep):
    """Root moments of seed 1, blade 1 over 900–920 s (thesis fig. 57) and their spectra."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    t = a.discard + np.arange(mx.shape[1]) * a.dt
    sel = (t >= 900) & (t <= 920) if t[-1] >= 920 else (t >= t[-1] - 20)
    fig, ax = plt.subplots(2, 2, figsize=(11, 6))
    ax[0, 0].plot(t[sel], mx[0, sel, 0] / 1e6)
    ax[0, 0].set_ylabel("root flapwise (thesis M_y) [MN m]")
    ax[1, 0].plot(t[sel], my[0, sel, 0] / 1e6)
    ax[1, 0].set_ylabel("root edgewise (thesis M_x) [MN m]")
    ax[1, 0].set_xlabel("t [s]")
    for i, x in enumerate((mx, my)):
        fr, pxx = welch(x[:, :, 0] - x[:, :, 0].mean(axis=1, keepdims=True), fs=1.0 / a.dt,
                        nperseg=min(4096, x.shape[1]), axis=-1)
        ax[i, 1].loglog(fr[1:], pxx.mean(axis=0)[1:])
        ax[i, 1].set_ylabel("PSD [(N m)²/Hz]")
        ax[i, 1].axvline(0.673 / (2 * np.pi), ls=":", c="k")
    ax[1, 1].set_xlabel("f [Hz] (dotted: 1P)")
    fig.suptitle(f"load case 2.1, {a.seeds} seeds (spectra: mean over seeds, blade 1)")
    fig.tight_layout()
    fig.savefig(a.fig, dpi=120)


if __name__ == "__main__":
    raise SystemExit(main())
