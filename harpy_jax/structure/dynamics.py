"""Hand-written wrappers around the generated equations of motion."""

from __future__ import annotations

import jax
from jax import lax

from . import _generated as gen


def dof_names(n_blades: int = 3) -> tuple[str, ...]:
    """Names of the state-vector entries, in order."""
    return tuple(f"blade{b}_mode{i}" for b in range(n_blades) for i in range(gen.N_MODES)) + gen.TOWER_DOFS


def n_dofs(n_blades: int = 3) -> int:
    return n_blades * gen.N_MODES + len(gen.TOWER_DOFS)


@jax.jit
def accelerations(q, qd, omega, omega_dot, azimuth, params, integrals, aero=None):
    """q̈ from M q̈ = F − C q̇ − K q (thesis 2.82).

    Arguments as :func:`harpy_jax.structure._generated.system_matrices`; returns (N,). Evaluated by
    the generated sparse fast path (``_generated.qdd_from_coefficients``: block solve with the
    constant blade–blade mass block, the same equations as system_matrices + :func:`spd_solve`).
    """
    return accelerations_from_coefficients(gen.coefficients(params, integrals), q, qd, omega, omega_dot, azimuth,
                                           params.blade_offset, aero)


@jax.jit
def accelerations_from_coefficients(coeffs, q, qd, omega, omega_dot, azimuth, blade_offset, aero=None,
                                    damping=None, tower_mask=None):
    """As :func:`accelerations`, from ``_generated.coefficients(params, integrals)`` computed once.

    damping: optional (N,) diagonal viscous damping (adds − damping ⊙ q̇ to the right-hand side);
    tower_mask: optional (n_tower,) 1/0 per tower DOF, 0 locks it (q̈ = 0, removed from the system).
    """
    return gen.qdd_from_coefficients(coeffs, q, qd, omega, omega_dot, azimuth, blade_offset, aero, damping,
                                     tower_mask)


@jax.jit
def accelerations_dense(coeffs, q, qd, omega, omega_dot, azimuth, blade_offset, aero=None):
    """Reference for the fast path: the dense M, C, K, F of system_matrices_from_coefficients and a
    14 × 14 Cholesky solve (:func:`spd_solve`)."""
    M, C, K, F = gen.system_matrices_from_coefficients(coeffs, q, qd, omega, omega_dot, azimuth, blade_offset, aero)
    return spd_solve(M, F - C @ qd - K @ q)


def spd_solve(M, b):
    """x = M⁻¹ b for symmetric positive definite M (Cholesky and two triangular solves; the lax
    primitives directly, which is cheaper per call than jax.scipy's cho_solve on CPU)."""
    L = lax.linalg.cholesky(M, symmetrize_input=False)
    y = lax.linalg.triangular_solve(L, b[:, None], left_side=True, lower=True)
    return lax.linalg.triangular_solve(L, y, left_side=True, lower=True, transpose_a=True)[:, 0]


def kinetic_energy(q, qd, omega, omega_dot, azimuth, params, integrals):
    """½ q̇ᵀ M q̇ — the part of the kinetic energy carried by q̇ (all of it at Ω = 0)."""
    M = gen.mass_matrix(q, qd, omega, omega_dot, azimuth, params, integrals)
    return 0.5 * qd @ M @ qd


@jax.jit
def frame_tensors(q, azimuth, params):
    """A01, A12, A23 (blade, 3, 3), A34 at the current state (exact trigonometry)."""
    return gen.frame_tensors(q, azimuth, params)


@jax.jit
def section_kinematics(q, qd, omega, azimuth, params, sections):
    """(r0, v4), each (blade, sec, 3): section positions in frame 0 and absolute velocities in
    frame 4 (exact kinematics, thesis 2.19 and 2.27)."""
    return gen.section_positions_and_velocities(q, qd, omega, azimuth, params, sections)


__all__ = ["accelerations", "accelerations_from_coefficients", "accelerations_dense", "spd_solve", "dof_names", "frame_tensors", "kinetic_energy", "n_dofs", "section_kinematics"]
