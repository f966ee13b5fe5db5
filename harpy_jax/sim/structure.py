"""The flexible turbine in the simulator: the generated structural equations (``derive``) coupled
to the unsteady BEM.

* :func:`structural_inputs` — the one place where the blade mode shapes come from: the ``modes``
  engineer's :func:`harpy_jax.structure.modes.modal_inputs` when it is installed, else a small
  internal fallback (polynomial, mass-orthogonal shapes on the turbine's own mass distribution,
  with DTU-10-MW-like frequencies). Swapping the source is one line.
* :class:`FlexibleKinematics` — the section kinematics of the deformed turbine (exact, from the
  generated ``section_positions_and_velocities``) behind the same interface as the rigid one, plus
  the generalised accelerations ``q̈`` of M q̈ + C q̇ + K q = F (thesis 2.82) with the aerodynamic
  forces of the sections as generalised forces.

Degrees of freedom whose own frequency √(K_ii/M_ii) is too high for the explicit time step (the
DTU 10 MW's tower-top tilt spring is 1e17 N m/rad: rigid) are locked at zero; which ones is
decided once, on the host, when the model is built (``active``); with the implicit Newmark-β
step (:mod:`harpy_jax.sim.newmark`) they may be kept active (``Case.lock_stiff_dofs = False``). A small modal structural damping
(``damping_ratio``, default 0.5 %, HAWC2's DTU 10 MW blades have a logarithmic decrement of about
3 %) is added to the generated equations, which have none.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import cho_factor, cho_solve
from jaxtyping import Array, Float

from ..structure import _generated as gen
from ..structure.integrals import ModalIntegrals, SectionModes, aero_integrals
from ..structure.params import StructuralParams
from ..turbine import Turbine
from .kinematics import AbstractKinematics, SectionKinematics, _mm, _mtv, _mv, basis_motion, frame_motion

# Fallback frequencies [Hz] (DTU 10 MW RWT standstill blade modes: 1st flap, 1st edge, 2nd flap).
_FALLBACK_HZ = (0.61, 0.93, 1.74, 1.9, 3.3, 4.0)


def _fallback_inputs(turbine: Turbine, n_modes: int):
    """Polynomial mode shapes, Gram–Schmidt orthogonal under the blade's mass (flap: even index
    along y4, edge: odd index along x4), at the structure's stations."""
    st = turbine.structure
    span = np.asarray(st.span)
    hub = float(turbine.rotor.hub_radius)
    m = np.asarray(st.mass)
    s = (span - span[0]) / (span[-1] - span[0])
    w = np.concatenate([[0.0], np.diff(span)])
    w = 0.5 * (w + np.concatenate([np.diff(span), [0.0]])) * m
    fam = {0: [], 1: []}
    phi_x = np.zeros((n_modes, span.size))
    phi_y = np.zeros((n_modes, span.size))
    for i in range(n_modes):
        f = fam[i % 2]
        p = s ** (2 + 2 * len(f))
        for o in f:
            p = p - (np.sum(w * p * o) / np.sum(w * o * o)) * o
        p = p / abs(p[-1])
        f.append(p)
        (phi_y if i % 2 == 0 else phi_x)[i] = p
    omega = 2.0 * math.pi * np.asarray(_FALLBACK_HZ[:n_modes])
    pf = turbine.planform
    x0 = np.interp(span, np.asarray(pf.span), np.asarray(pf.sweep))
    y0 = np.interp(span, np.asarray(pf.span), np.asarray(pf.prebend))
    integrals = ModalIntegrals.from_shapes(hub + span, m, phi_x, phi_y, omega, x0, y0)
    sections = SectionModes.from_shapes(hub + np.asarray(pf.span), hub + span, phi_x, phi_y,
                                        np.asarray(pf.sweep), np.asarray(pf.prebend))
    return integrals, sections


def structural_inputs(turbine: Turbine, n_modes: int = gen.N_MODES):
    """``(ModalIntegrals, SectionModes, source)`` for the turbine's blades.

    Uses ``harpy_jax.structure.modes.modal_inputs`` (the finite-element modal solver) when it is
    available, else the polynomial fallback; ``source`` names which.
    """
    try:
        from ..structure.modes import modal_inputs  # the modes engineer's solver
    except ImportError:
        integrals, sections = _fallback_inputs(turbine, n_modes)
        return integrals, sections, "fallback polynomial shapes"
    integrals, sections = _in_float64(lambda tb: modal_inputs(tb, n_modes=n_modes), turbine)
    return integrals, sections, "harpy_jax.structure.modes"


def _x64_context():
    """JAX's context manager that turns float64 on (``jax.enable_x64`` from jax 0.5 on, before
    that ``jax.experimental.enable_x64``)."""
    if hasattr(jax, "enable_x64"):
        return jax.enable_x64(True)
    from jax.experimental import enable_x64  # jax < 0.5

    return enable_x64()


def _in_float64(fn, turbine: Turbine):
    """``fn(turbine)`` computed in float64 and returned in the turbine's dtype.

    The finite-element modal analysis behind the modal integrals is ill-conditioned (bending
    stiffnesses of 1e10 N m² beside shear and axial ones orders of magnitude apart): in float32 the
    DTU 10 MW's modal frequencies come out up to 2.3 rad/s off and the modal masses wrong by up
    to 350 times their float64 value, which moved case 2.0's mean tower-top yaw moment by −20 %.
    So, when the turbine is not float64 (a float32 run), its floating arrays are upcast and the
    analysis runs under JAX's float64 switch; the results are cast back to the turbine's dtype and
    enter the simulation as constants (no derivative with respect to the blade structure in a
    float32 run; float64 runs, where derivatives are taken, call ``fn`` directly as before). A
    turbine whose arrays are being traced is passed through unchanged."""
    leaves = jax.tree_util.tree_leaves(turbine)
    dtype = jnp.result_type(turbine.planform.span)
    if dtype == jnp.float64 or any(isinstance(x, jax.core.Tracer) for x in leaves):
        return fn(turbine)

    def floating(x):
        return isinstance(x, (np.ndarray, jax.Array)) and jnp.issubdtype(x.dtype, jnp.floating)

    with _x64_context():
        out = fn(jax.tree_util.tree_map(lambda x: np.asarray(x, np.float64) if floating(x) else x, turbine))
        out = jax.tree_util.tree_map(lambda x: np.asarray(x) if isinstance(x, jax.Array) else x, out)
    # back outside the float64 switch: floating arrays in the turbine's dtype, the others as they are
    return jax.tree_util.tree_map(
        lambda x: jnp.asarray(x, dtype if floating(x) else None) if isinstance(x, np.ndarray) else x, out)


class FlexibleKinematics(AbstractKinematics):
    """Kinematics and dynamics of the flexible turbine (generated equations, thesis ch. 2).

    Attributes:
        params: structural constants (tilt, cone, springs, masses); ``blade_offset`` is set to
            2π b / B so that the azimuth convention is that of :class:`RigidKinematics`
            (blade 1 at ψ = 0 points down).
        integrals: blade modal integrals.
        sections: the aerodynamic sections seen by the structure.
        damping: (dof,) added viscous damping per DOF [N s/m or N m s/rad] (diagonal).
        active: indices of the DOFs that move (static); the others are locked at 0.
        coefficients: the generated equations' time-invariant coefficient arrays
            (``_generated.coefficients(params, integrals)``), computed once when the model is
            built (None: computed at each call). Rebuild the model, or set this to None, after
            changing ``params`` or ``integrals``.
        aero_weights: (sec, basis) quadrature weight × basis function of each section for the
            force integrals ∫ f4_c B_k dz (``integrals.aero_integrals``), precomputed likewise.

    Locked DOFs are kept out of the solve by a mask, not by index gathers: their rows and columns
    of M are replaced by the identity and their right-hand sides by 0, which decouples them
    exactly (q̈ = 0) and leaves the active block's Cholesky factor as it was.
    """

    params: StructuralParams
    integrals: ModalIntegrals
    sections: SectionModes
    damping: Float[Array, " dof"]
    active: tuple[int, ...] = eqx.field(static=True)
    coefficients: dict | None = None
    aero_weights: Float[Array, "sec basis"] | None = None

    def _mask(self, dtype):
        n = self.n_dof
        return jnp.asarray(np.isin(np.arange(n), np.asarray(self.active, dtype=np.int64)), dtype)

    def _aero(self, f4):
        if self.aero_weights is None:
            return aero_integrals(f4, self.sections)
        # ∫ f4_c B_k dz as one matrix product over the sections, (blade·3, sec) × (sec, basis):
        # as a broadcast product and sum XLA fused the whole per-section force computation into
        # the (blade, sec, 3, basis) loop and evaluated it once per basis function (10 ×)
        return jnp.einsum("bsc,sk->bck", f4, self.aero_weights)

    def _matrices(self, q, qd, omega, omega_dot, azimuth, f4):
        aero = self._aero(f4)
        if self.coefficients is None:
            return gen.system_matrices(q, qd, omega, omega_dot, azimuth, self.params, self.integrals, aero)
        return gen.system_matrices_from_coefficients(self.coefficients, q, qd, omega, omega_dot, azimuth,
                                                     self.params.blade_offset, aero)

    @property
    def n_dof(self) -> int:
        return gen.N_MODES * int(self.params.blade_offset.shape[0]) + len(gen.TOWER_DOFS)

    def _frames(self, q, azimuth):
        """``(a02, a23, a34, a04)`` at the state; A_23, A_34 and A_04 per blade."""
        n_b = int(self.params.blade_offset.shape[0])
        a01, a12, a23, a34_one = gen.frame_tensors(q, azimuth, self.params)
        a02 = _mm(a12, a01)
        a34 = jnp.broadcast_to(a34_one, (n_b, 3, 3))
        return a02, a23, a34, _mm(a34, _mm(a23, a02[None]))

    def _frames_and_hub(self, q, azimuth):
        """``(a02, a23, a34, a04, hub0)``: :meth:`_frames` and the rotor centre in frame 0 (tower top
        (q_tx, q_ty, −h_t) plus the tilted shaft), the function the frame motion differentiates."""
        p = self.params
        nb = gen.N_MODES * int(p.blade_offset.shape[0])
        a02, a23, a34, a04 = self._frames(q, azimuth)
        zero = jnp.zeros((), q.dtype)
        hub0 = jnp.stack([q[nb], q[nb + 1], -p.tower_height]) + _mtv(a02, jnp.stack([zero, -p.shaft_length, zero]))
        return a02, a23, a34, a04, hub0

    def __call__(self, rotor, planform, azimuth, omega, q, qd):
        """The section kinematics at the state. Positions and velocities are those of the generated
        ``section_positions_and_velocities`` (2.19, 2.27; equal to round-off, tested), evaluated
        from the frame motion: x0 = hub0 + A_04ᵀ r4 and v4 = A_04 ḣub0 + W1 r4 + ṙ4 with
        W1 = A_04 Ȧ_04ᵀ (a forward-mode derivative of the frames along (q̇, Ω)): the sines and
        cosines are those of the per-blade 3 × 3 tensors, computed once per blade. The generated
        per-section function has them inline, and XLA fused them into the (case, blade, section,
        component) loop of x0 and v4, recomputing 5 transcendentals per element (measured: the
        largest kernel of the batched RK4 step, benchmarks/results/README.md)."""
        p = self.params
        n_b = rotor.n_blades
        dtype = jnp.result_type(planform.span)
        nb = n_b * gen.N_MODES
        zero = jnp.zeros((), dtype)
        psi = jnp.asarray(azimuth, dtype)
        (a02, a23, a34, a04, hub0), (_, _, _, a04_d, hub0_d) = jax.jvp(
            self._frames_and_hub, (q, psi), (qd, jnp.asarray(omega, dtype)))
        w1 = _mm(a04, jnp.swapaxes(a04_d, -1, -2))  # (blade, 3, 3)
        v_hub4 = _mv(a04, jnp.broadcast_to(hub0_d, (n_b, 3)))  # (blade, 3)
        qb = q[:nb].reshape(n_b, gen.N_MODES)
        qdb = qd[:nb].reshape(n_b, gen.N_MODES)
        sec = self.sections
        # Σ_m q_bm φ_m(s) as a fused product and sum (3 modes; no dot kernel).
        dx = jnp.sum(qb[:, :, None] * sec.phi_x[None], axis=1)
        dy = jnp.sum(qb[:, :, None] * sec.phi_y[None], axis=1)
        z = jnp.broadcast_to(sec.z, dx.shape)
        r4 = jnp.stack([sec.x0[None, :] + dx, sec.y0[None, :] + dy, z], -1)
        rd4 = jnp.stack([jnp.sum(qdb[:, :, None] * sec.phi_x[None], axis=1),
                         jnp.sum(qdb[:, :, None] * sec.phi_y[None], axis=1), jnp.zeros_like(dx)], -1)
        x0 = hub0[None, None, :] + _mtv(a04[:, None], r4)
        v4 = v_hub4[:, None, :] + _mv(w1[:, None], r4) + rd4
        r3 = _mtv(a34[:, None], r4)
        r_plane = jnp.sqrt(r3[..., 0] ** 2 + r3[..., 2] ** 2)
        qt = q[nb:]
        eta = p.blade_offset
        tip4 = jnp.stack([dx[:, -1], dy[:, -1], jnp.zeros_like(dx[:, -1])], -1)
        return SectionKinematics(
            x0=x0, v4=v4, r3=r3, r4=r4, r_plane=r_plane, a04=a04, a34=a34, a23=a23, a02=a02,
            hub0=hub0, azimuth_b=azimuth + eta, tip_deflection4=tip4,
            tower_top0=jnp.stack([qt[0], qt[1], zero]),
        )

    def inertia_basis(self, rotor, planform, structure, azimuth, omega, omega_dot, q, qd, qdd):
        """See :meth:`AbstractKinematics.inertia_basis`; the basis of the generated equations
        (``_generated.BASIS``: 1, z, x0, y0, φ_x, φ_y) and its mass matrix ``integrals.mass``
        (the structural stations' trapezoid quadrature, the very integrals of M, C, K, F;
        ``structure`` is not read).

        A point of the blade is at x0(t) = hub0 + A_04ᵀ r4, r4 = (x0 + Σ φ_x q, y0 + Σ φ_y q, z)
        (the generated kinematics, 2.19); its acceleration a4 = A_04 ä_hub + W2 r4 + 2 W1 ṙ4 + r̈4
        (:func:`~harpy_jax.sim.kinematics.basis_motion`) with the frame's motion differentiated
        along (q̇, q̈, ψ̇ = Ω, Ω̇) from ``frame_tensors`` and the rotor-centre position: every
        inertial term of the model (centripetal, Coriolis, Ω̇, tower-top and shaft-torsion
        motion, vibration). Gravity is ``params.gravity`` along +z0."""
        p = self.params
        dtype = q.dtype
        n_b = int(p.blade_offset.shape[0])
        nb = n_b * gen.N_MODES
        zero = jnp.zeros((), dtype)

        def frame(q_, psi):
            _, _, _, a04, hub0 = self._frames_and_hub(q_, psi)
            return a04, hub0

        f = lambda a: jnp.asarray(a, dtype)  # noqa: E731
        a04, w1, w2, acc_hub4 = frame_motion(frame, (q, f(azimuth)), (qd, f(omega)), (qdd, f(omega_dot)))
        shape = (n_b, gen.N_MODES)
        r, c = basis_motion(a04, w1, w2, acc_hub4, jnp.stack([zero, zero, f(rotor.hub_radius)]),
                            q[:nb].reshape(shape), qd[:nb].reshape(shape), qdd[:nb].reshape(shape))
        g0 = jnp.stack([zero, zero, f(p.gravity)])
        return self.integrals.mass, r, c, _mv(a04, jnp.broadcast_to(g0, (n_b, 3)))

    def accelerations(self, q, qd, omega, omega_dot, azimuth, f4):
        """q̈ (dof,) for the aerodynamic forces per length ``f4`` (blade, sec, 3) in frame 4."""
        nb = gen.N_MODES * int(self.params.blade_offset.shape[0])
        if all(i in self.active for i in range(nb)):
            # The generated sparse fast path (derive): blade blocks, Schur complement on the tower
            # DOFs; locked tower DOFs masked.
            coeffs = gen.coefficients(self.params, self.integrals) if self.coefficients is None else self.coefficients
            mask = jnp.asarray([float(nb + k in self.active) for k in range(len(gen.TOWER_DOFS))], q.dtype)
            return gen.qdd_from_coefficients(coeffs, q, qd, omega, omega_dot, azimuth, self.params.blade_offset,
                                             self._aero(f4), self.damping, mask)
        m, c, k, f = self._matrices(q, qd, omega, omega_dot, azimuth, f4)
        rhs = f - jnp.sum(c * qd[None, :], -1) - jnp.sum(k * q[None, :], -1) - self.damping * qd
        if len(self.active) == self.n_dof:
            return cho_solve(cho_factor(m), rhs)
        mask = self._mask(m.dtype)
        m_a = m * (mask[:, None] * mask[None, :]) + jnp.diag(1.0 - mask)
        return cho_solve(cho_factor(m_a), rhs * mask)

    def static_deflection(self, q, omega, azimuth, f4):
        """q with K q = F (no inertia, q̇ = 0) on the active DOFs, for forces ``f4``."""
        zero = jnp.zeros_like(q)
        _, _, k, f = self._matrices(q, zero, omega, jnp.zeros_like(omega), azimuth, f4)
        idx = jnp.asarray(self.active, jnp.int32)
        q_a = jnp.linalg.solve(k[idx][:, idx], f[idx])
        return zero.at[idx].set(q_a)


_system_matrices = eqx.filter_jit(gen.system_matrices)
_coefficients = eqx.filter_jit(gen.coefficients)


def flexible_kinematics(turbine: Turbine, dt: float, *, damping_ratio: float = 0.005,
                        omega: float = 0.0, max_omega_dt: float = 1.0) -> tuple[FlexibleKinematics, str]:
    """Build :class:`FlexibleKinematics` for ``turbine`` (host side, once per model).

    DOFs with √(K_ii/M_ii) · dt > ``max_omega_dt`` at rotor speed ``omega`` are locked (RK4 is
    stable to ω dt ≈ 2.8; 1 keeps it accurate; ``math.inf`` keeps every DOF active, for the
    implicit Newmark step, :mod:`harpy_jax.sim.newmark`); the added damping is 2 ζ ω_i M_ii with
    ζ = ``damping_ratio``. The generated matrices and coefficient arrays are evaluated
    jit-compiled (op by op they take a minute on a loaded 2-core machine). Returns the model and a
    note naming the mode source and the locked DOFs.
    """
    integrals, sections, source = structural_inputs(turbine)
    params = StructuralParams.from_turbine(turbine)
    n_b = turbine.rotor.n_blades
    dtype = jnp.result_type(turbine.planform.span)
    params = eqx.tree_at(lambda p: p.blade_offset, params,
                         jnp.asarray([2.0 * math.pi * b / n_b for b in range(n_b)], dtype))
    n = gen.N_MODES * n_b + len(gen.TOWER_DOFS)
    q0 = jnp.zeros((n,), dtype)
    m, _, k, _ = _system_matrices(q0, q0, jnp.asarray(omega, dtype), jnp.asarray(0.0, dtype),
                                  jnp.asarray(0.0, dtype), params, integrals)
    m_d, k_d = np.diag(np.asarray(m)), np.diag(np.asarray(k))
    w = np.sqrt(np.maximum(k_d, 0.0) / m_d)
    active = tuple(int(i) for i in np.nonzero(w * dt <= max_omega_dt)[0])
    damping = jnp.asarray(2.0 * damping_ratio * w * m_d, dtype)
    names = [f"blade{b}_mode{i}" for b in range(n_b) for i in range(gen.N_MODES)] + list(gen.TOWER_DOFS)
    locked = [names[i] for i in range(n) if i not in active]
    note = f"modes: {source}; locked DOFs: {', '.join(locked) or 'none'}"
    aero_weights = jnp.asarray((sections.basis() * sections.weights[None, :]).T, dtype)
    kin = FlexibleKinematics(params=params, integrals=integrals, sections=sections, damping=damping,
                             active=active, coefficients=None, aero_weights=aero_weights)
    return with_structure(kin), note


def with_structure(kin: FlexibleKinematics, *, params: StructuralParams | None = None,
                   active: tuple[int, ...] | None = None) -> FlexibleKinematics:
    """``kin`` with other structural constants and/or active DOFs, its precomputed coefficient
    arrays (re)computed for the params (jit-compiled)."""
    params = kin.params if params is None else params
    active = kin.active if active is None else tuple(int(i) for i in active)
    return FlexibleKinematics(params=params, integrals=kin.integrals, sections=kin.sections, damping=kin.damping,
                              active=active, coefficients=_coefficients(params, kin.integrals),
                              aero_weights=kin.aero_weights)
