"""The unsteady blade-element-momentum step (thesis §4.2), vectorised over blades × sections.

One call evaluates, for every section at once and for a given aerodynamic state (filtered induced
velocities, stall separation factors):

1. the relative velocity ₄u_rel = ₄u + ₄w − ₄v in frame 4 (§4.2) from the wind at the section's
   position, the induced velocity (kept in the shaft frame O3 and turned to O4 with A_34) and the
   section's absolute velocity;
2. the inflow angle φ = atan2(u_rel,y, −u_rel,x) (3.52) and the angle of attack
   α = φ − (θ_p + β) (3.57);
3. C_l, C_d from the (dynamic-stall) polars, the lift and drag per length (3.55, 3.56) and the
   forces per length in frame 4, f_x = l sin φ − d cos φ (along the section's motion, torque-wise),
   f_y = l cos φ + d sin φ (along the rotor axis, thrust-wise) (3.58-3.59);
4. the axial induction a = −n·w / |u| (3.83, signed), Glauert's f_g (3.84), Prandtl's F
   (3.74-3.75) and the quasi-steady induced velocity of yawed momentum theory (3.80-3.82)

       ₄w_qs = −B l [sin φ, cos φ, 0] / (4 π ρ r F |₄u + f_g n (n·₄w)|)

   (the thesis prints +sin φ in 3.82; the induced swirl opposes the force on the blade, so its
   x component is negative, which gives the usual (1 + a') Ω r; we use the physical sign) —
   ``induction="thesis"``, the default. ``induction="hawc2"`` replaces this step by HAWC2's
   (:func:`hawc2_induced_velocity`: a = p(C_T/F) with Madsen et al.'s 2020 a(C_T) polynomial,
   C_T on the section's free wind speed, the axial induced velocity normal to the rotor);
   ``"hawc2_yaw"`` multiplies that a by Madsen et al.'s reduction in yaw K_a(C_T, θ)
   (:func:`madsen_yaw_factor`). Both skip Glauert's f_g (the polynomial is its high-thrust
   branch) also in the skew angle's u';
5. the skew angle χ of the wake (3.92) from the blade-averaged ₂u' at r/R = 0.7, Burton's check
   χ_B = (1 + 0.6 a) θ_yaw (3.93), and Glauert's azimuthal correction (3.94)
   w = w_0 [1 + (r/R) tan(χ/2) cos(ψ_b − ψ_w)] with ψ_w the downwind azimuth, applied to the
   filtered induced velocity before it is used (the thesis's order, §3.10).

The state derivatives (dynamic inflow 3.85-3.88, dynamic stall 3.89-3.90) come from the
``inflow`` and ``stall`` families; this module only wires them.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._fastmath import atan2
from . import skew
from .bem_core import RHO_AIR, glauert_factor, hawc2_axial_induction, prandtl_tip_loss
from .inflow import AbstractDynamicInflow, OyeDynamicInflow
from .polars import SectionPolars
from .stall import AbstractDynamicStall, OyeDynamicStall


def _safe_norm(v: Float[Array, "... 3"], axis: int = -1, eps: float = 1e-12) -> Float[Array, "..."]:
    """|v| with a finite gradient at v = 0 (double-where)."""
    sq = jnp.sum(v * v, axis=axis)
    ok = sq > eps
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)


def _mv(a: Float[Array, "... 3 3"], v: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """a · v as an elementwise product and a sum over the last axis (XLA fuses it with its
    neighbours; a batched ``dot`` of 3 × 3 blocks is a separate, slow kernel on the CPU)."""
    return jnp.sum(a * v[..., None, :], axis=-1)


def _mtv(a: Float[Array, "... 3 3"], v: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """aᵀ · v (elementwise, see :func:`_mv`)."""
    return jnp.sum(a * v[..., :, None], axis=-2)


INDUCTIONS = ("thesis", "hawc2", "hawc2_yaw")
"""The quasi-steady induction models of :class:`UnsteadyBEM` (see the module docstring)."""

STEADY_A_CT = {"thesis": "glauert", "hawc2": "hawc2", "hawc2_yaw": "hawc2"}
"""The steady solver's momentum relation (``a_ct`` of :func:`harpy_jax.aero.steady.steady_state`)
that matches each of :data:`INDUCTIONS` — the one place that pairs them, for a steady design (a
controller's K and minimum-pitch table, a decomposition) of a time simulation: ``"thesis"`` →
``"glauert"`` (the steady default, 3.80/3.84), ``"hawc2"`` and ``"hawc2_yaw"`` → ``"hawc2"``
(the same a(C_T) polynomial; the steady solver has no yaw reduction, which is 1 in axial flow)."""


def steady_a_ct(induction: str) -> str:
    """The steady ``a_ct`` of the time simulation's ``induction`` (:data:`STEADY_A_CT`)."""
    if induction not in STEADY_A_CT:
        raise ValueError(f"induction: expected one of {list(INDUCTIONS)}, got {induction!r}")
    return STEADY_A_CT[induction]


class UnsteadyBEM(eqx.Module):
    """Options of the unsteady BEM (all switches static: they pick branches, not values).

    Attributes:
        inflow: dynamic-inflow model (Øye's by default).
        stall: dynamic-stall model (Øye's by default).
        rho: air density [kg/m³].
        tip_loss: Prandtl's tip loss on (3.74-3.75).
        glauert: Glauert's correction on (3.84).
        skew: Glauert's skewed-wake correction on (3.94).
        drag: section drag on (off for the actuator-disc check).
        skew_radius: r/R where the skew angle is evaluated (0.7, §3.10).
        induction: the quasi-steady induced velocity, one of :data:`INDUCTIONS`: ``"thesis"``
            (yawed momentum theory with Glauert's correction, 3.80–3.84), ``"hawc2"`` (HAWC2's
            a(C_T) polynomial, :func:`hawc2_induced_velocity`; ``glauert`` is then ignored) or
            ``"hawc2_yaw"`` (that with :func:`madsen_yaw_factor`).
    """

    inflow: AbstractDynamicInflow = OyeDynamicInflow()
    stall: AbstractDynamicStall = OyeDynamicStall()
    rho: Float[Array, ""] = RHO_AIR
    tip_loss: bool = eqx.field(static=True, default=True)
    glauert: bool = eqx.field(static=True, default=True)
    skew: bool = eqx.field(static=True, default=True)
    drag: bool = eqx.field(static=True, default=True)
    skew_radius: float = eqx.field(static=True, default=0.7)
    induction: str = eqx.field(static=True, default="thesis")

    def __check_init__(self):
        if self.induction not in INDUCTIONS:
            raise ValueError(f"UnsteadyBEM.induction: expected one of {list(INDUCTIONS)}, got {self.induction!r}")

    @property
    def steady_a_ct(self) -> str:
        """The steady solver's ``a_ct`` that matches :attr:`induction` (:func:`steady_a_ct`)."""
        return steady_a_ct(self.induction)


class AeroEvaluation(eqx.Module):
    """Everything one aerodynamic evaluation gives (per blade and section unless said).

    Forces are per unit length of blade span [N/m], in frame 4; velocities [m/s]; angles [rad];
    ``stall_rate`` is the dynamic-stall state's time derivative d f_s/dt [1/s] at this α;
    ``cm`` the static polar's moment coefficient about c/4 (nose-up positive) at this α, for the
    blade torsion (:mod:`harpy_jax.sim.torsion`).
    """

    f4: Float[Array, "blade sec 3"]
    lift: Float[Array, "blade sec"]
    drag: Float[Array, "blade sec"]
    alpha: Float[Array, "blade sec"]
    phi: Float[Array, "blade sec"]
    v_rel: Float[Array, "blade sec"]
    cl: Float[Array, "blade sec"]
    cd: Float[Array, "blade sec"]
    cm: Float[Array, "blade sec"]
    a: Float[Array, "blade sec"]
    a_prime: Float[Array, "blade sec"]
    tip_loss: Float[Array, "blade sec"]
    w_qs3: Float[Array, "blade sec 3"]
    w3: Float[Array, "blade sec 3"]
    skew_angle: Float[Array, ""]
    skew_angle_burton: Float[Array, ""]
    stall_rate: Float[Array, "blade sec"]


# C_T / F is clipped to this before HAWC2's polynomial (a(2) = 1.43), a guard: with this relation
# the tip section (F = 0) carries no load (:func:`evaluate`), so C_T / F stays finite elsewhere.
HAWC2_CT_MAX = 2.0
# The tangential momentum balance divides by 1 − a; below this it is held (a guard).
_ONE_MINUS_A_MIN = 0.1


def madsen_yaw_factor(ct: Float[Array, "..."], yaw: Float[Array, "..."]) -> Float[Array, "..."]:
    """The reduction K_a(C_T, θ) of the axial induction in yawed inflow that Madsen et al. (2020)
    fitted to actuator-disc computations, a = K_a · p(C_T/F)::

        K_a = k3 C³ + k2 C² + k1 C + 1,  C = min(max(C_T, 0), 0.9),
        k3 = −0.6481 θ³ + 2.1667 θ² − 2.0705 θ,
        k2 =  0.8646 θ³ − 2.6145 θ² + 2.1735 θ,
        k1 = −0.1640 θ³ + 0.4438 θ² − 0.5136 θ,

    θ the angle between the free wind and the rotor axis [rad]. The coefficients are those of the
    ``Madsen`` thrust-induction model of MITRotor (Howland Lab, MIT, which cites Madsen et al.
    2020); we have not checked them against the paper's text. K_a = 1 at θ = 0; at θ = 15° and
    C_T = 0.8, K_a = 0.966.
    """
    k3 = ((-0.6481 * yaw + 2.1667) * yaw - 2.0705) * yaw
    k2 = ((0.8646 * yaw - 2.6145) * yaw + 2.1735) * yaw
    k1 = ((-0.1640 * yaw + 0.4438) * yaw - 0.5136) * yaw
    c = jnp.clip(ct, 0.0, 0.9)
    return ((k3 * c + k2) * c + k1) * c + 1.0


def hawc2_induced_velocity(
    f4: Float[Array, "blade sec 3"],
    u4: Float[Array, "blade sec 3"],
    n4: Float[Array, "blade 3"],
    r_plane: Float[Array, "blade sec"],
    tip_f: Float[Array, "blade sec"],
    n_blades: int,
    rho,
    yaw_reduction: bool = False,
):
    """HAWC2's quasi-steady induced velocity (Madsen et al., Wind Energ. Sci. 5, 2020): the axial
    induction from the local thrust coefficient through HAWC2's a(C_T) polynomial, normal to the
    rotor, instead of the thesis's yawed momentum theory with Glauert's correction (3.80–3.84).

    With V = |u| the free wind speed at the section (the local free stream of the polar grid's
    point, Madsen et al. §2; not its component normal to the rotor), the blade's force along the
    rotor axis n per unit rotor-plane radius B (f·n) / cos γ (γ the local cone angle, cos γ =
    √(1 − (n·z4)²), dl/dr = 1/cos γ) gives

        C_T = B (f·n) / (cos γ · ½ ρ V² 2π r),    a = p(C_T / F)  (× K_a in yaw),

    p = :func:`~harpy_jax.aero.bem_core.hawc2_axial_induction`, C_T/F clipped to
    ``HAWC2_CT_MAX``, K_a = :func:`madsen_yaw_factor` with ``yaw_reduction``. The axial induced
    velocity is w_n = −a V along n (normal to the rotor plane, whatever the yaw), the tangential
    one from the torque's momentum balance with the same F, a'Ω r = B f_t / (cos γ 4π ρ r F V (1 − a)),
    against the section's motion. Lightly loaded in axial flow (p(C) ≈ C/4, i.e. C_T/F ≈ 4a(1 − a)
    at first order) this is the thesis's 3.81–3.82 with the drag in the forces; in yaw it differs:
    the thesis's momentum speed |u0 + f_g w_n| exceeds V (1 − a), so for a given thrust the
    thesis has less induction (Glauert's C_T = 4a √(1 − a(2 cos θ − a)) against 4a(1 − a)).
    The steady solver's ``a_ct="hawc2"`` is the same relation (its C_T/F = 4k(1 − a)² is
    B f_axial / (½ ρ V² 2π r F) there), so a time run starts from that equilibrium.

    Returns ``(w_t, w_n)`` [m/s]: w_t along the section's motion x4 (negative for a driving
    section), w_n along the shaft axis (negative: against the wind). NaN-free: V → 0 gives 0.
    """
    v_ref = _safe_norm(u4)
    v_ok = v_ref > 1e-6
    v_s = jnp.where(v_ok, v_ref, 1.0)
    f_n = jnp.sum(f4 * n4[:, None, :], -1)
    cos_g = jnp.sqrt(jnp.maximum(1.0 - n4[:, 2:3] ** 2, 1e-6))  # (blade, 1)
    q_ring = 0.5 * rho * v_s * v_s * 2.0 * jnp.pi * r_plane * cos_g
    ct = n_blades * f_n / q_ring
    a = hawc2_axial_induction(jnp.clip(ct / tip_f, -1.0, HAWC2_CT_MAX))
    if yaw_reduction:
        yaw = skew.angle_to_axis(u4, jnp.broadcast_to(n4[:, None, :], u4.shape))
        a = a * madsen_yaw_factor(ct, yaw)
    one_m_a = jnp.maximum(1.0 - a, _ONE_MINUS_A_MIN)
    w_t = -n_blades * f4[..., 0] / (4.0 * jnp.pi * rho * r_plane * cos_g * tip_f * v_s * one_m_a)
    return jnp.where(v_ok, w_t, 0.0), jnp.where(v_ok, -a * v_s, 0.0)


def skew_geometry(
    u4: Float[Array, "blade sec 3"],
    w4: Float[Array, "blade sec 3"],
    f_g: Float[Array, "blade sec"],
    a: Float[Array, "blade sec"],
    n4: Float[Array, "blade 3"],
    a24: Float[Array, "blade 3 3"],
    a23: Float[Array, "blade 3 3"],
    r_plane: Float[Array, "blade sec"],
    skew_radius: float,
):
    """Skew angle χ (3.92), Burton's χ_B (3.93) and cos(ψ_b − ψ_w) per blade (for 3.94).

    ``u' = u + f_g n (n·w)`` is interpolated to r/R = ``skew_radius`` on each blade, turned to the
    non-rotating nacelle frame O2 and averaged over the blades; n̂ is the shaft axis y2. The
    angles are those of :mod:`harpy_jax.aero.skew` (3.92: :func:`~harpy_jax.aero.skew.skew_angle`,
    3.93: :func:`~harpy_jax.aero.skew.burton_skew_angle` of
    :func:`~harpy_jax.aero.skew.yaw_angle`, the downwind direction:
    :func:`~harpy_jax.aero.skew.cos_to_downwind` of the blade's radial axis).
    Returns ``(chi, chi_burton, cos_rel)`` with ``cos_rel`` of shape (blade,).
    """
    n_sec = r_plane.shape[-1]
    big_r = r_plane[:, -1:]
    # Linear-interpolation weights at r/R = skew_radius along each blade: (blade, sec).
    x_target = skew_radius * big_r  # (blade, 1)
    i = jnp.clip(jnp.sum(r_plane <= x_target, axis=-1) - 1, 0, n_sec - 2)  # (blade,)
    sec = jnp.arange(n_sec)
    lo_mask = sec[None, :] == i[:, None]
    hi_mask = sec[None, :] == i[:, None] + 1
    r_lo = jnp.sum(jnp.where(lo_mask, r_plane, 0.0), -1, keepdims=True)
    r_hi = jnp.sum(jnp.where(hi_mask, r_plane, 0.0), -1, keepdims=True)
    t = (x_target - r_lo) / (r_hi - r_lo)  # (blade, 1)
    wts = jnp.where(lo_mask, 1.0 - t, 0.0) + jnp.where(hi_mask, t, 0.0)
    wn4 = (f_g * jnp.sum(w4 * n4[:, None, :], -1))[..., None] * n4[:, None, :]
    u_prime4_r = jnp.sum(wts[..., None] * (u4 + wn4), axis=1)  # (blade, 3)
    u4_r = jnp.sum(wts[..., None] * u4, axis=1)
    a_r = jnp.sum(wts * a, axis=-1)
    u_prime2 = jnp.mean(_mtv(a24, u_prime4_r), axis=0)  # (3,)
    u2 = jnp.mean(_mtv(a24, u4_r), axis=0)
    chi = skew.skew_angle(u_prime2)
    chi_burton = skew.burton_skew_angle(skew.yaw_angle(u2), jnp.mean(a_r))
    # The blade's radial unit vector in O2 (its in-plane direction): the row e_z of A_23.
    radial2 = a23[:, 2, :]
    cos_rel = skew.cos_to_downwind(radial2, jnp.broadcast_to(u_prime2, radial2.shape))
    return chi, chi_burton, cos_rel


def evaluate(
    bem: UnsteadyBEM,
    sp: SectionPolars,
    chord: Float[Array, " sec"],
    twist: Float[Array, " sec"],
    pitch: Float[Array, ""],
    n_blades: int,
    r_plane: Float[Array, "blade sec"],
    a34: Float[Array, "blade 3 3"],
    a24: Float[Array, "blade 3 3"],
    a23: Float[Array, "blade 3 3"],
    u4: Float[Array, "blade sec 3"],
    v4: Float[Array, "blade sec 3"],
    w3_filtered: Float[Array, "blade sec 3"],
    f_s: Float[Array, "blade sec"],
    omega: Float[Array, ""],
) -> AeroEvaluation:
    """One unsteady-BEM evaluation for given aerodynamic states (see the module docstring).

    Args:
        bem: options.
        sp: section polars (per section).
        chord, twist: planform at the sections [m], [rad]; ``twist`` (sec,) or, with the blade
            torsion's elastic twist added, (blade, sec).
        pitch: collective pitch θ_p [rad].
        n_blades: B.
        r_plane: distance from the rotor axis [m].
        a34, a24, a23: frame tensors per blade.
        u4: free wind at the sections in frame 4 [m/s].
        v4: absolute section velocity in frame 4 [m/s].
        w3_filtered: the dynamic-inflow output W (before the skew correction), frame 3 [m/s].
        f_s: dynamic-stall separation factors.
        omega: rotor speed [rad/s] (for a').

    The frame-3 induced velocity's component along the shaft is its y component, and A_34 is a
    rotation, so n·w is taken as w_3,y (= (A_34 w_3)·(A_34 e_y)) without turning w to frame 4
    first; the dynamic-stall rate comes from the same polar lookup as the coefficients
    (``AeroEvaluation.stall_rate``).
    """
    dtype = u4.dtype
    big_r = r_plane[:, -1:]
    chord = jnp.broadcast_to(chord, r_plane.shape)
    twist = jnp.broadcast_to(twist, r_plane.shape)
    n4 = a34[:, :, 1]  # shaft axis y3 in frame-4 components (A_34 e_y)
    a34_b = a34[:, None]  # (blade, 1, 3, 3)

    # Axial induction and Glauert's factor from the filtered induced velocity (3.83-3.84).
    u_norm = _safe_norm(u4)
    u_norm_safe = jnp.where(u_norm > 1e-6, u_norm, 1.0)
    a_filtered = -w3_filtered[..., 1] / u_norm_safe

    if bem.skew:
        use_fg = bem.glauert and bem.induction == "thesis"
        f_g0 = glauert_factor(a_filtered) if use_fg else jnp.ones_like(a_filtered)
        w4_filtered = _mv(a34_b, w3_filtered)
        chi, chi_b, cos_rel = skew_geometry(
            u4, w4_filtered, f_g0, a_filtered, n4, a24, a23, r_plane, bem.skew_radius
        )
        half_tan = jnp.tan(0.5 * chi)
        factor = 1.0 + (r_plane / big_r) * half_tan * cos_rel[:, None]
        w3 = w3_filtered * factor[..., None]
    else:
        chi = jnp.zeros((), dtype)
        chi_b = jnp.zeros((), dtype)
        w3 = w3_filtered
    w4 = _mv(a34_b, w3)

    # Relative velocity, inflow angle and angle of attack (§4.2, 3.52, 3.57).
    u_rel4 = u4 + w4 - v4
    ux, uy = u_rel4[..., 0], u_rel4[..., 1]
    v_rel_sq = ux * ux + uy * uy
    v_ok = v_rel_sq > 1e-12
    v_rel = jnp.where(v_ok, jnp.sqrt(jnp.where(v_ok, v_rel_sq, 1.0)), 0.0)
    phi = jnp.where(v_ok, atan2(jnp.where(v_ok, uy, 0.0), jnp.where(v_ok, -ux, 1.0)), 0.0)
    alpha = phi - (pitch + twist)
    v_rel_safe = jnp.where(v_ok, v_rel, 1.0)
    sin_phi = jnp.where(v_ok, uy / v_rel_safe, 0.0)
    cos_phi = jnp.where(v_ok, -ux / v_rel_safe, 1.0)

    cl, cd, cm, stall_rate = bem.stall.coefficients_and_rate(f_s, alpha, v_rel, chord, sp)
    if not bem.drag:
        cd = jnp.zeros_like(cd)
    if bem.tip_loss:
        tip_f = prandtl_tip_loss(r_plane, big_r, n_blades, sin_phi)
    else:
        tip_f = jnp.ones_like(r_plane)
    # Lift, drag and the forces per length (3.55-3.59), with sin φ, cos φ from the velocity triangle.
    q_c = 0.5 * bem.rho * v_rel_sq * chord
    if bem.induction != "thesis" and bem.tip_loss:
        # HAWC2's relation a = p(C_T/F) has no equilibrium where F = 0 (the tip section, r = R):
        # no circulation there, so no lift or drag, as the steady solver (and AeroDyn's a = 1,
        # a' = -1 at F = 0). C_T = 0 then gives zero induction at that section.
        q_c = jnp.where(tip_f > 0.0, q_c, 0.0)
    lift = q_c * cl
    drag = q_c * cd
    f_axial = lift * cos_phi + drag * sin_phi
    f_tangential = lift * sin_phi - drag * cos_phi
    f4 = jnp.stack([f_tangential, f_axial, jnp.zeros_like(f_axial)], -1)

    wn = w3[..., 1]  # n·w
    a_ind = -wn / u_norm_safe
    # the tip section itself has F = 0: the thesis's relation divides by it (its code's 1e-3)
    tip_f = jnp.maximum(tip_f, 1e-3)
    if bem.induction == "thesis":
        # Yawed momentum theory (3.80-3.82) with the corrected induced velocity.
        f_g = glauert_factor(a_ind) if bem.glauert else jnp.ones_like(a_ind)
        u_prime = _safe_norm(u4 + (f_g * wn)[..., None] * n4[:, None, :])
        scale = -n_blades * lift / (4.0 * jnp.pi * bem.rho * r_plane * tip_f * jnp.maximum(u_prime, 1e-3))
        # w_qs4 = scale · [sin φ, cos φ, 0]; to frame 3 with A_43 = A_34ᵀ (rows 0 and 1 of A_34).
        w_qs3 = scale[..., None] * (sin_phi[..., None] * a34_b[..., 0, :]
                                    + cos_phi[..., None] * a34_b[..., 1, :])
    else:
        w_t, w_n = hawc2_induced_velocity(
            f4, u4, n4, r_plane, tip_f, n_blades, bem.rho, yaw_reduction=bem.induction == "hawc2_yaw")
        # the swirl along the section's motion (x4 in frame 3: row 0 of A_34), the axial part along
        # the shaft (y3)
        w_qs3 = (w_t[..., None] * a34_b[..., 0, :]).at[..., 1].add(w_n)

    omega_r = omega * r_plane
    r_ok = jnp.abs(omega_r) > 1e-9
    a_prime = jnp.where(r_ok, -w4[..., 0] / jnp.where(r_ok, omega_r, 1.0), 0.0)
    return AeroEvaluation(
        f4=f4, lift=lift, drag=drag, alpha=alpha, phi=phi, v_rel=v_rel, cl=cl, cd=cd, cm=cm,
        a=a_ind, a_prime=a_prime, tip_loss=tip_f, w_qs3=w_qs3, w3=w3,
        skew_angle=chi, skew_angle_burton=chi_b, stall_rate=stall_rate,
    )
