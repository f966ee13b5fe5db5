"""Element-level blade-element-momentum physics (thesis chapter 3), pure and NaN-safe.

Every function here is elementwise, works on any broadcast-compatible shapes (explicitly equal
shapes under ``jax_numpy_rank_promotion="raise"``, or scalars) and has finite values *and*
gradients at its singular points (sin φ → 0, r → R, a → 1), using the double-``where`` trick:
the unsafe branch is evaluated on a safe substitute input so that its derivative is never NaN.

Signs follow the thesis (§3.4, fig. 314): φ is the inflow angle between the rotor plane (the
rotation direction) and the relative velocity, positive when the wind comes from upwind;
α = φ − (θ_p + β) (3.57). Per unit blade length,

* f_axial      = l cos φ + d sin φ   (thesis f_y, 3.59; along the rotor axis, thrust-wise, positive
  downwind), dT = B f_axial dr (3.64);
* f_tangential = l sin φ − d cos φ   (thesis f_x, 3.58; in the rotor plane, positive in the
  direction that drives the rotor), dM = r B f_tangential dr (3.65).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._fastmath import arccos

RHO_AIR = 1.225
"""Air density [kg/m³] (ISO standard atmosphere at sea level; the DTU 10 MW HAWC2 model's value)."""

# Below this |sin φ| the tip-loss exponent is evaluated on a substitute (F → 1 there is reached
# smoothly because f → ∞ makes exp(−f) → 0 anyway; the substitute only keeps derivatives finite).
_SIN_PHI_MIN = 1e-8
# exp(-f) for f above this is 0 to double precision (exp(-40) ≈ 4e-18); arccos'(0) is finite.
_F_EXP_MAX = 40.0


def prandtl_tip_loss(r: ArrayLike, tip_radius: ArrayLike, n_blades: int | ArrayLike,
                     sin_phi: ArrayLike) -> Array:
    """Prandtl's tip-loss factor F (thesis 3.74–3.75).

    F = (2/π) arccos(exp(−f)),  f = (B/2) (R − r)/(r |sin φ|).

    Args:
        r: section radius from the rotor axis [m].
        tip_radius: rotor radius R [m].
        n_blades: number of blades B [-].
        sin_phi: sine of the inflow angle [-]; |sin φ| is used (the loss does not depend on the
            sign of the inflow).

    Returns:
        F in [0, 1]: 0 at the tip (r = R), → 1 inboard or as sin φ → 0. Values and gradients are
        finite everywhere, including at r = R (where arccos has an infinite derivative: there the
        value 0 is returned with zero derivative), r ≥ R (F = 0) and sin φ = 0 (F = 1).
    """
    r = jnp.asarray(r)
    sin_phi = jnp.asarray(sin_phi)
    abs_s = jnp.abs(sin_phi)
    ok_s = abs_s > _SIN_PHI_MIN
    safe_s = jnp.where(ok_s, abs_s, 1.0)
    gap = tip_radius - r
    inside = gap > 0.0
    safe_gap = jnp.where(inside, gap, 1.0)
    safe_r = jnp.where(r > 0.0, r, 1.0)
    f = 0.5 * n_blades * safe_gap / (safe_r * safe_s)
    # F ~ sqrt(f) as f → 0 (the tip): a floor of a few ulps keeps arccos' finite
    f_min = 16.0 * jnp.finfo(f.dtype).eps
    f = jnp.clip(f, f_min, _F_EXP_MAX)
    big = jnp.asarray(_F_EXP_MAX, dtype=f.dtype)
    f = jnp.where(ok_s, f, big)  # sin φ → 0: f → ∞, F → 1
    F = (2.0 / jnp.pi) * arccos(jnp.exp(-f))  # the vectorised arccos (harpy_jax._fastmath)
    return jnp.where(inside, F, 0.0)


def glauert_factor(a: ArrayLike) -> Array:
    """Glauert's correction factor f_g of the momentum equation (thesis 3.84).

    f_g = 1 for a ≤ 1/3, (5 − 3a)/4 for a > 1/3. Continuous at a = 1/3 (both give 1) with a kink;
    the derivative is 0 on the left branch and −3/4 on the right; finite for every a (a → 1 gives
    1/2).
    """
    a = jnp.asarray(a)
    return jnp.where(a <= 1.0 / 3.0, jnp.ones_like(a), 0.25 * (5.0 - 3.0 * a))


HAWC2_A_CT = (0.2460, 0.0586, 0.0883)
"""HAWC2's a(C_T) polynomial a = k1 C + k2 C² + k3 C³, the coefficients (k1, k2, k3) of Madsen,
Larsen, Pirrung, Li and Zahle, "Implementation of the blade element momentum model on a polar grid
and its aeroelastic load impact", Wind Energ. Sci. 5, 1–27, 2020 (their a(C_T) relation, with
C = C_T / F the local thrust coefficient over Prandtl's F, k0 = 0)."""


def hawc2_axial_induction(ct: ArrayLike) -> Array:
    """HAWC2's axial induction a(C) = k1 C + k2 C|C| + k3 C³ (:data:`HAWC2_A_CT`).

    For C ≥ 0 this is Madsen et al.'s (2020) polynomial; for C < 0 (a section that pushes the wind
    downstream) it is continued oddly, a(−C) = −a(C), so that a(C) is smooth (C¹, with a'(0) = k1)
    through C = 0 and a = 0 at C = 0. Unlike Glauert's correction (3.84, a kink at a = 1/3) the
    polynomial has a continuous slope everywhere: a'(C) = k1 + 2 k2 |C| + 3 k3 C² > 0.
    It matches momentum theory, C = 4a(1 − a), at light loading (a'(0) = 0.246 ≈ 1/4) and bends
    above it at high loading (a(1) = 0.393, where 4a(1 − a) = 1 has a = 1/2).
    """
    ct = jnp.asarray(ct)
    k1, k2, k3 = HAWC2_A_CT
    return ct * (k1 + k2 * jnp.abs(ct) + k3 * ct * ct)


def hawc2_axial_induction_slope(ct: ArrayLike) -> Array:
    """da/dC of :func:`hawc2_axial_induction`, k1 + 2 k2 |C| + 3 k3 C² (> 0, continuous)."""
    ct = jnp.asarray(ct)
    k1, k2, k3 = HAWC2_A_CT
    return k1 + 2.0 * k2 * jnp.abs(ct) + 3.0 * k3 * ct * ct


def section_loads(rho: ArrayLike, chord: ArrayLike, v_rel_sq: ArrayLike, cl: ArrayLike,
                  cd: ArrayLike, phi: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """Lift, drag and their axial and tangential components per unit length (thesis 3.55–3.63).

    Args:
        rho: air density [kg/m³].
        chord: chord [m].
        v_rel_sq: squared relative speed in the section plane [m²/s²].
        cl, cd: lift and drag coefficients [-].
        phi: inflow angle [rad].

    Returns:
        (lift, drag, f_axial, f_tangential) [N/m]: lift ⟂ and drag ∥ to the relative velocity,
        f_axial = l cos φ + d sin φ (thesis f_y), f_tangential = l sin φ − d cos φ (thesis f_x).
    """
    q_c = 0.5 * jnp.asarray(rho) * jnp.asarray(v_rel_sq) * jnp.asarray(chord)
    lift = q_c * cl
    drag = q_c * cd
    c, s = jnp.cos(phi), jnp.sin(phi)
    f_axial = lift * c + drag * s
    f_tangential = lift * s - drag * c
    return lift, drag, f_axial, f_tangential
