"""Linearisation of the flexible turbine and its Campbell diagram (issue 6, item 5).

The simulator's coupled first-order system (:func:`harpy_jax.sim.model.rates`: the generated
structural equations M q̈ + C q̇ + K q = F of :mod:`harpy_jax.sim.structure` with the unsteady BEM's
forces) is linearised with ``jax.jacfwd`` about a steady operating point at a prescribed, constant
rotor speed Ω:

* ``aero="off"``: the structure alone (no aerodynamic forces; at standstill in still air);
* ``aero="quasi_steady"`` (default): the structure (q, q̇) with the aerodynamic forces linearised
  at the operating point while the dynamic-inflow and dynamic-stall states are held at their
  steady values (frozen wake): the forces respond at once to the sections' motion — the
  aerodynamic damping and stiffness of quasi-steady aerodynamics;
* ``aero="coupled"``: the whole first-order state, q, q̇ *and* the inflow and stall states of the
  simulator; its structural modes are found by matching the quasi-steady ones (MAC of the
  structural part, and the distance of the eigenvalues).

The operating point is the simulator's own steady state (:func:`harpy_jax.sim.model.initial_state`:
induction, stall and the static deflection under aerodynamic and centrifugal loads). By default
gravity is switched off for the linearisation, as in HAWCStab2, so the steady state is the same
on every blade; the rotor's tilt is kept. The Jacobian is taken at ``n_azimuth`` rotor positions in
[0, 2π/B) (the blades' states carried along), each is transformed to multi-blade coordinates
(:mod:`harpy_jax.linear.mbc`) and the MBC matrices are averaged (azimuth-averaged MBC, Bir 2008).
Locked DOFs (the tower-top tilt spring of the DTU 10 MW is rigid, 1e17 N m/rad) are left out.

The eigenvalues λ = σ + iω of the averaged matrix give the ground-fixed damped frequencies ω/2π
and damping ratios −σ/|λ|. Modes are named by their dominant participation: the modal kinetic
energy of the MBC coordinates — for blade mode i (modal mass m_i) B m_i |a_0|² (collective),
B m_i |(a_c ± i a_s)/2|² (forward, backward whirl), for a tower DOF M_jj |q_j|² — and each named
mode gets one eigenvalue by an assignment that maximises the total participation
(``scipy.optimize.linear_sum_assignment``), so the curves stay one mode each across rotor speeds.
The names: "tower fore-aft" (u_ty, downwind), "tower side-side" (u_tx), "tower yaw" (θ_tz),
"drivetrain" (θ_sy: with Ω prescribed, the rotor twisting on the shaft spring against a generator
that holds its speed), and per blade mode ("1st flap", "1st edge", "2nd flap" from the modal
solver) "BW", "FW" and "collective".
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .._errors import InputError
from ..structure import _generated as gen
from . import mbc

AERO_KINDS = ("off", "quasi_steady", "coupled")
TOWER_NAMES = {
    "u_tx": "tower side-side",
    "u_ty": "tower fore-aft",
    "theta_tx": "tower tilt",
    "theta_tz": "tower yaw",
    "theta_sy": "drivetrain",
}
LOCK_GROUPS = ("tower", "blades", "drivetrain")


def campbell_model(turbine, *, dt: float = 0.02, damping_ratio: float = 0.005, gravity: bool = False,
                   lock: tuple[str, ...] = (), dynamic_inflow: bool = True, dynamic_stall: bool = True,
                   inflow_model: str = "blade", lock_omega: float | None = None):
    """The simulator's flexible :class:`~harpy_jax.sim.model.SimModel` set up for linearisation.

    Args:
        turbine: the turbine.
        dt: the time step that decides, as in the simulator, which stiff DOFs are locked.
        damping_ratio: the simulator's diagonal structural damping (fraction of critical per DOF).
        gravity: keep gravity (default off, so that the steady state is the same on every blade).
        lock: extra DOF groups to lock: "tower" (all tower-top DOFs), "blades", "drivetrain" (θ_sy).
        dynamic_inflow, dynamic_stall, inflow_model: the unsteady-BEM options (as a case's).
        lock_omega: rotor speed for the simulator's lock test (default: the rated speed).
    Returns:
        ``(model, names)`` with ``names`` the DOF names of the full q.
    """
    from ..aero.polars import section_polars
    from ..sim.case import Case
    from ..sim.model import SimModel
    from ..sim.simulate import bem_options
    from ..sim.structure import flexible_kinematics, with_structure

    bad = [g for g in lock if g not in LOCK_GROUPS]
    if bad:
        raise InputError("campbell_model", "lock", f"groups from {LOCK_GROUPS}", bad)
    omega = float(turbine.controller.rated_rotor_speed) if lock_omega is None else float(lock_omega)
    kin, _ = flexible_kinematics(turbine, dt, damping_ratio=damping_ratio, omega=omega)
    n_b = turbine.rotor.n_blades
    nb = n_b * gen.N_MODES
    names = [f"blade{b}_mode{i}" for b in range(n_b) for i in range(gen.N_MODES)] + list(gen.TOWER_DOFS)
    active = list(kin.active)
    if "blades" in lock:
        active = [i for i in active if i >= nb]
    if "tower" in lock:
        active = [i for i in active if i < nb]
    if "drivetrain" in lock:
        active = [i for i in active if names[i] != "theta_sy"]
    params = kin.params
    if not gravity:
        params = eqx.tree_at(lambda p: p.gravity, params, jnp.zeros_like(params.gravity))
    kin = with_structure(kin, params=params, active=tuple(active))
    case = Case(dynamic_inflow=dynamic_inflow, dynamic_stall=dynamic_stall, inflow_model=inflow_model)
    model = SimModel(turbine=turbine, polars=eqx.filter_jit(section_polars)(turbine.polars, turbine.planform.rel_thickness),
                     bem=bem_options(case), kinematics=kin, dt=dt, unroll_stages=False)
    return model, names


def operation(model, rotor_speed, wind_speed, pitch):
    """The :class:`~harpy_jax.sim.model.Operation` of a steady, uniform wind at a constant Ω and pitch."""
    from ..sim.model import Operation, Schedule
    from ..wind import PowerLawShear

    dtype = jnp.result_type(model.turbine.planform.span)
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    wind = PowerLawShear(speed=f(wind_speed), ref_height=f(model.turbine.rotor.hub_height), exponent=f(0.0),
                         yaw=f(0.0))
    return Operation(wind=wind, rotor_speed=Schedule.constant(f(rotor_speed)), pitch=Schedule.constant(f(pitch)))


def _zero_state(model, op):
    from ..sim.model import SimState

    dtype = jnp.result_type(model.turbine.planform.span)
    n = model.n_dof
    z = jnp.zeros((), dtype)
    return SimState(t=z, azimuth=z, inflow=None, stall=None, q=jnp.zeros((n,), dtype), qd=jnp.zeros((n,), dtype))


def steady_point(model, op, aero: str = "quasi_steady", n_iter: int = 8):
    """The steady state about which to linearise (a :class:`~harpy_jax.sim.model.SimState`).

    With aerodynamics: :func:`harpy_jax.sim.model.initial_state`. Without: the static deflection
    under the centrifugal (and, if on, gravity) loads alone; the inflow and stall states are None.
    """
    from ..sim.model import initial_state

    if aero != "off":
        return initial_state(model, op)
    s = _zero_state(model, op)
    omega = op.rotor_speed(s.t)
    n_b, n_sec = model.n_blades, model.turbine.planform.span.shape[-1]
    f4 = jnp.zeros((n_b, n_sec, 3), s.q.dtype)
    q = jax.lax.fori_loop(0, n_iter, lambda _, q: model.kinematics.static_deflection(q, omega, s.azimuth, f4), s.q)
    return eqx.tree_at(lambda st: st.q, s, q)


def _aero_leaves_blade(tree, n_blades):
    """Blade label of every entry of ``ravel_pytree(tree)`` (−1 for non-rotating ones)."""
    labels = []
    for leaf in jax.tree_util.tree_leaves(tree):
        size = int(np.prod(leaf.shape))
        if leaf.ndim >= 2 and leaf.shape[0] == n_blades:
            labels.append(np.repeat(np.arange(n_blades), size // n_blades))
        else:
            labels.append(-np.ones(size, int))
    return np.concatenate(labels) if labels else np.zeros(0, int)


def state_layout(model, state, aero: str):
    """``(blade, kind)`` labels of the linear state: q (active), q̇ (active) [, inflow and stall].

    ``blade`` is the blade of each entry (−1: non-rotating), ``kind`` 0 for q, 1 for q̇, 2 aero.
    """
    idx = np.asarray(model.kinematics.active)
    nb = model.n_blades * gen.N_MODES
    bq = np.where(idx < nb, idx // gen.N_MODES, -1)
    blade = [bq, bq]
    kind = [np.zeros(idx.size, int), np.ones(idx.size, int)]
    if aero == "coupled":
        ba = _aero_leaves_blade((state.inflow, state.stall), model.n_blades)
        blade.append(ba)
        kind.append(np.full(ba.size, 2))
    return np.concatenate(blade), np.concatenate(kind)


def _rhs(model, op, state, aero):
    """``x -> ẋ`` of the linear state at ``state`` (its azimuth, time and operating point)."""
    from ..sim.model import aero_of, rates

    idx = jnp.asarray(model.kinematics.active, jnp.int32)
    na = len(model.kinematics.active)
    n_b, n_sec = model.n_blades, model.turbine.planform.span.shape[-1]
    zero_q = jnp.zeros_like(state.q)
    if aero == "coupled":
        _, unravel = ravel_pytree((state.inflow, state.stall))

    def f(x):
        q = zero_q.at[idx].set(x[:na])
        qd = zero_q.at[idx].set(x[na:2 * na])
        s = eqx.tree_at(lambda st: (st.q, st.qd), state, (q, qd))
        if aero == "coupled":
            inflow, stall = unravel(x[2 * na:])
            s = eqx.tree_at(lambda st: (st.inflow, st.stall), s, (inflow, stall))
            d, _, _ = rates(model, s, op)
            return jnp.concatenate([d.q[idx], d.qd[idx], ravel_pytree((d.inflow, d.stall))[0]])
        omega = op.rotor_speed(s.t)
        if aero == "off":
            f4 = jnp.zeros((n_b, n_sec, 3), q.dtype)
        else:
            f4 = aero_of(model, s, op)[3].f4
        qdd = model.kinematics.accelerations(q, qd, omega, jnp.zeros_like(omega), s.azimuth, f4)
        return jnp.concatenate([qd[idx], qdd[idx]])

    x0 = jnp.concatenate([state.q[idx], state.qd[idx]])
    if aero == "coupled":
        x0 = jnp.concatenate([x0, ravel_pytree((state.inflow, state.stall))[0]])
    return f, x0


@eqx.filter_jit
def linear_system(model, op, aero: str = "quasi_steady", n_azimuth: int = 4, state=None):
    """The azimuth-averaged MBC system matrix at one operating point, and what names its modes.

    Returns ``(A_mbc, mass_diag, state)``: the (n, n) averaged MBC matrix of :func:`state_layout`'s
    state, the diagonal of the mass matrix on the active DOFs (for the participation weights) and
    the steady state used.
    """
    if aero not in AERO_KINDS:
        raise InputError("linear_system", "aero", " or ".join(AERO_KINDS), aero)
    state = steady_point(model, op, aero) if state is None else state
    blade, _ = state_layout(model, state, aero)
    groups = mbc.blade_groups(blade, model.n_blades)
    omega = op.rotor_speed(state.t)
    dtype = state.q.dtype
    psis = jnp.arange(n_azimuth, dtype=dtype) * (2.0 * jnp.pi / (model.n_blades * n_azimuth))

    def at(psi):
        s = eqx.tree_at(lambda st: st.azimuth, state, psi)
        f, x0 = _rhs(model, op, s, aero)
        a = jax.jacfwd(f)(x0)
        return mbc.to_mbc(a, psi, omega, groups, model.n_blades)

    a_mbc = jnp.mean(jax.lax.map(at, psis), 0)
    p = model.kinematics.params
    m, _, _, _ = gen.system_matrices(state.q, jnp.zeros_like(state.q), omega, jnp.zeros_like(omega),
                                     state.azimuth, p, model.kinematics.integrals)
    idx = jnp.asarray(model.kinematics.active, jnp.int32)
    return a_mbc, jnp.diag(m)[idx], state


# ---------------------------------------------------------------------------------------------
# Eigenvalues, participation and names (host side, numpy)


def mode_groups(model, blade_mode_names):
    """The named modes and how to read their energy from the q-part of an MBC eigenvector.

    Returns a list of ``(name, kind, slots, dof)``: kind "tower" (slot of the DOF), or "blade" with
    ``slots = (collective, cos, sin)`` positions and ``dof`` the blade mode index.
    """
    if model.n_blades != 3:
        raise InputError("mode_groups", "n_blades", "3 (the names use the 1P cyclic pair)", model.n_blades)
    active = list(model.kinematics.active)
    nb = model.n_blades * gen.N_MODES
    out = []
    for i in range(gen.N_MODES):
        slots = tuple(active.index(b * gen.N_MODES + i) for b in range(3)) if i in active else None
        if slots is None:
            continue
        nm = blade_mode_names[i] if i < len(blade_mode_names) else f"blade mode {i + 1}"
        for which in ("BW", "FW", "collective"):
            out.append((f"{nm} {which}", which, slots, i))
    for j, dof in enumerate(gen.TOWER_DOFS):
        if nb + j in active:
            out.append((TOWER_NAMES[dof], "tower", (active.index(nb + j),), nb + j))
    return out


def participation(vec_q, mass_diag, groups):
    """(n_groups,) energy fractions of one eigenvector's q-part (MBC coordinates)."""
    e = np.zeros(len(groups))
    for g, (_, which, slots, _) in enumerate(groups):
        if which == "tower":
            e[g] = mass_diag[slots[0]] * abs(vec_q[slots[0]]) ** 2
            continue
        m = mass_diag[slots[0]]
        a0, ac, a_s = vec_q[slots[0]], vec_q[slots[1]], vec_q[slots[2]]
        fw, bw = mbc.whirl_split(ac, a_s)
        e[g] = 3.0 * m * {"collective": abs(a0) ** 2, "FW": fw**2, "BW": bw**2}[which]
    return e / max(e.sum(), 1e-300)


def _assign(score):
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(-score)
    return dict(zip(cols.tolist(), rows.tolist()))  # group -> eigenvalue


def named_modes(a_mbc, mass_diag, groups, n_active, reference=None):
    """Eigen-analysis of one MBC matrix: ``{name: (frequency_hz, damping_ratio, vec_q)}``.

    ``reference`` (the same dict of the quasi-steady system) switches to matching by MAC of the
    q-part and eigenvalue distance (for the coupled system with its many aerodynamic modes).
    """
    lam, vec = np.linalg.eig(np.asarray(a_mbc))
    keep = lam.imag > 1e-6
    lam, vec = lam[keep], vec[:, keep]
    vq = vec[:n_active]
    w = np.sqrt(np.maximum(np.asarray(mass_diag), 0.0))
    if reference is None:
        score = np.stack([participation(vq[:, k], mass_diag, groups) for k in range(lam.size)])
    else:
        score = np.full((lam.size, len(groups)), -1e9)
        for g, (name, *_rest) in enumerate(groups):
            if name not in reference:
                continue
            f_ref, z_ref, v_ref, lam_ref = reference[name]
            a = w * v_ref
            b = w[:, None] * vq
            mac = np.abs(np.conj(a) @ b) ** 2 / (np.vdot(a, a).real * np.sum(np.abs(b) ** 2, 0))
            score[:, g] = mac - np.abs(lam - lam_ref) / abs(lam_ref)
    out = {}
    for g, k in _assign(score).items():
        lk = lam[k]
        out[groups[g][0]] = (lk.imag / (2.0 * math.pi), -lk.real / abs(lk), vq[:, k], lk)
    return out


def blade_mode_names(turbine):
    from ..structure.modes import blade_modes

    return blade_modes(turbine, gen.N_MODES).names


def campbell(turbine, rotor_speed, wind_speed, pitch, *, aero: str = "quasi_steady", n_azimuth: int = 4,
             model=None, **model_kw):
    """Damped frequencies and damping ratios of the named turbine modes at a series of operating points.

    Args:
        turbine: the turbine.
        rotor_speed, wind_speed, pitch: (n,) operating points [rad/s, m/s, rad]. Points with
            Ω = 0 and no wind are analysed with ``aero="off"`` (standstill in still air).
        aero: "off", "quasi_steady" or "coupled" (module docstring).
        model: a model from :func:`campbell_model` (else built with ``model_kw``).
    Returns:
        ``{"rotor_speed_rpm", "wind_m_s", "pitch_deg", "aero", "modes": [{"name", "frequency_hz",
        "damping_ratio"}]}`` (NaN where a mode was not found).
    """
    if aero not in AERO_KINDS:
        raise InputError("campbell", "aero", " or ".join(AERO_KINDS), aero)
    if model is None:
        model, _ = campbell_model(turbine, **model_kw)
    om = np.atleast_1d(np.asarray(rotor_speed, float))
    v = np.broadcast_to(np.asarray(wind_speed, float), om.shape)
    th = np.broadcast_to(np.asarray(pitch, float), om.shape)
    groups = mode_groups(model, blade_mode_names(turbine))
    n_active = len(model.kinematics.active)
    res = {name: ([], []) for name, *_ in groups}
    for o, vi, ti in zip(om, v, th):
        op = operation(model, o, vi, ti)
        kind = "off" if (o == 0.0 and vi == 0.0) or aero == "off" else "quasi_steady"
        a, md, state = linear_system(model, op, kind, n_azimuth)
        modes = named_modes(a, np.asarray(md), groups, n_active)
        if aero == "coupled" and kind != "off":
            a_c, md_c, _ = linear_system(model, op, "coupled", n_azimuth, state)
            ref = {k: (f, z, vq, lk) for k, (f, z, vq, lk) in modes.items()}
            modes = named_modes(a_c, np.asarray(md_c), groups, n_active, reference=ref)
        for name in res:
            f, z = modes.get(name, (math.nan, math.nan))[:2]
            res[name][0].append(float(f))
            res[name][1].append(float(z))
    return {
        "rotor_speed_rpm": (om * 30.0 / math.pi).tolist(),
        "wind_m_s": v.tolist(),
        "pitch_deg": np.degrees(th).tolist(),
        "aero": aero,
        "modes": [{"name": k, "frequency_hz": f, "damping_ratio": z} for k, (f, z) in res.items()],
    }
