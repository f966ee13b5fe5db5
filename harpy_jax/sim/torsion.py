"""Quasi-static blade torsion: the elastic twist of each section under its aerodynamic torque.

The blade's first torsion mode (about 6 Hz on the DTU 10 MW) is far above the rotor's load
frequencies, so the twist follows the load quasi-statically. Per blade and section (vectorised
over blades × sections, cumulative trapezoid sums along the span as small matrix products, no
Python loops):

1. the torsional moment per length about the shear centre (SC), positive towards feather (the
   pitch convention: it lowers the angle of attack),

       m_θ = −[ c_m ½ ρ W² c² + (Δ × f)_z4 ],

   the aerodynamic pitching moment about the aerodynamic centre (AC, c/4 from the leading edge;
   c_m of the polars, positive nose-up: the HAWC2 pc files' convention, c_m < 0 for a cambered
   aerofoil at positive lift) and the moment of the section's force per length f (lift and drag,
   frame 4, acting at the AC) about the SC; Δ = AC − SC in the section plane. Nose-up is a
   positive rotation about +z4 (the leading edge, along +x4 at zero twist, turns towards +y4,
   downwind), feather a negative one, hence the minus;
2. optionally (``geometric``) the torque of the outboard forces about the local axis of the bent
   and prebent blade: T_g(r) = −t̂(r) · ∫_r^R (p(s) − p(r)) × f(s) ds with p the shear-centre line
   (the section reference line ``r4`` of the kinematics — prebend and flap/edge deflection — plus
   the SC's offset from the reference point) and t̂ its unit tangent (along the deflected line, so
   that a straight coned or tilted blade gives no torque), written with cumulative integrals
   A(r) = ∫_r^R p × f ds and B(r) = ∫_r^R f ds as T_g = −t̂ · (A − p × B);
3. the torque carried at r, T(r) = ∫_r^R m_θ ds + T_g(r), and the elastic twist
   θ_el(r) = ∫_0^r T(s) / GJ(s) ds (trapezoid rule both ways: exact for a uniform cantilever under
   a uniform moment, θ = m (R r − r²/2)/GJ), positive towards feather; it is added to the
   section's pitch + twist in the angle of attack.

Left out: the torsion from gravity and inertia through the centre-of-mass offset (zero in the
mean over a revolution: the weight's moment is cyclic; the centrifugal force has no moment about
a chordwise offset, and the propeller moment Ω² m r_i² sin 2θ / 2 is, estimated, ~20 N m/m at mid
span at rated speed against ~3 kN m/m of aerodynamic moment), the axial-load coupling and the torsional
dynamics (quasi-static, see :func:`harpy_jax.sim.model.step`).

Section geometry (HAWC2 st conventions, :class:`~harpy_jax.turbine.BladeStructure`): x_sh, y_sh
are the SC's offsets from the half chord (c2) in the chord frame, x towards the leading edge (the
HAWC2 blade frame's x at zero twist, :func:`harpy_jax.io.convert.planform_from_c2`), y = z × x
(towards the suction side, downwind at zero twist). The section's reference point (where the
kinematics puts it) is at ``pitch_axis`` of the chord from the leading edge, i.e. at
x = c (½ − pitch_axis) from the half chord. With the chord turned by θ = pitch + twist (+ θ_el)
towards feather, the chord frame's axes in frame 4 are e_x = (cos θ, −sin θ, 0) and
e_y = (sin θ, cos θ, 0).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..turbine import Turbine


AC_FROM_HALF_CHORD = 0.25
"""The aerodynamic centre (c/4 from the leading edge) from the half chord, towards the leading edge,
as a fraction of the chord."""


def cumulative_trapezoid_matrices(span):
    """``(to_tip, from_root, ddz)``, (sec, sec) NumPy arrays on the stations ``span`` (sec,):
    f @ to_tip = ∫_r^R f ds and f @ from_root = ∫_0^r f ds at each station (trapezoid rule; f held
    constant below span[0]) for f (..., sec), and ddz @ x the derivative along the span of x
    (sec, ...) (second-order central differences, one-sided at the ends, as ``numpy.gradient``).

    The cumulative sums as (sec × sec) matrices: one small matrix product per integral instead of
    reversed cumulative sums and concatenations (fewer kernels in the time step)."""
    x = np.asarray(span, dtype=float)
    n = x.size
    dx = np.diff(x)
    to_tip = np.zeros((n, n))
    from_root = np.zeros((n, n))
    for i in range(n):  # host side, once per model: segment k = [x_k, x_k+1]
        for k in range(i, n - 1):
            to_tip[k, i] += 0.5 * dx[k]
            to_tip[k + 1, i] += 0.5 * dx[k]
        from_root[0, i] += x[0]
        for k in range(i):
            from_root[k, i] += 0.5 * dx[k]
            from_root[k + 1, i] += 0.5 * dx[k]
    ddz = np.stack([np.gradient(np.eye(n)[:, j], x) for j in range(n)], axis=1)
    return to_tip, from_root, ddz


class QuasiStaticTorsion(eqx.Module):
    """The blade's torsion at the aerodynamic sections (module docstring).

    Attributes:
        span: the sections' positions along the blade axis from the root [m], (sec,).
        gj: torsional stiffness at the sections [N m²], (sec,).
        sc_from_ac: the shear centre relative to the aerodynamic centre in the chord frame
            [m], (sec, 2) (x towards the leading edge, y towards the suction side).
        sc_from_ref: the shear centre relative to the section's reference point (``r4``) in the
            chord frame [m], (sec, 2).
        to_tip, from_root, ddz: the span's quadrature and difference matrices
            (:func:`cumulative_trapezoid_matrices` of ``span``; rebuild with
            :meth:`from_turbine` after changing ``span``).
        geometric: the outboard forces' torque about the bent blade's axis on (static).
    """

    span: Float[Array, " sec"]
    gj: Float[Array, " sec"]
    sc_from_ac: Float[Array, "sec 2"]
    sc_from_ref: Float[Array, "sec 2"]
    to_tip: Float[Array, "sec sec"]
    from_root: Float[Array, "sec sec"]
    ddz: Float[Array, "sec sec"]
    geometric: bool = eqx.field(static=True, default=True)

    @classmethod
    def from_turbine(cls, turbine: Turbine, *, geometric: bool = True) -> "QuasiStaticTorsion":
        """GJ and the shear centre (st table) interpolated linearly to the planform's sections."""
        st, pf = turbine.structure, turbine.planform
        span = np.asarray(pf.span, dtype=float)
        s_st = np.asarray(st.span, dtype=float)
        gj = np.interp(span, s_st, np.asarray(st.gj, dtype=float))
        x_sh = np.interp(span, s_st, np.asarray(st.x_sh, dtype=float))
        y_sh = np.interp(span, s_st, np.asarray(st.y_sh, dtype=float))
        chord = np.asarray(pf.chord, dtype=float)
        x_ac = AC_FROM_HALF_CHORD * chord  # c/4 from the leading edge: +c/4 from the half chord
        x_ref = (0.5 - np.asarray(pf.pitch_axis, dtype=float)) * chord
        dtype = jnp.result_type(pf.span)
        to_tip, from_root, ddz = (jnp.asarray(a, dtype) for a in cumulative_trapezoid_matrices(span))
        return cls(
            span=jnp.asarray(span, dtype), gj=jnp.asarray(gj, dtype), to_tip=to_tip, from_root=from_root, ddz=ddz,
            sc_from_ac=jnp.asarray(np.stack([x_sh - x_ac, y_sh], -1), dtype),
            sc_from_ref=jnp.asarray(np.stack([x_sh - x_ref, y_sh], -1), dtype),
            geometric=geometric,
        )

    def scaled(self, chord, pitch_axis, chord_scale=1.0, stiffness_scale=1.0) -> "QuasiStaticTorsion":
        """This torsion for the blade with GJ × ``stiffness_scale`` and the chord × ``chord_scale``
        (``chord``, ``pitch_axis``: the unscaled planform at the sections): what :meth:`from_turbine`
        gives for that blade (the offsets are linear in the chord), in ``jnp`` so that the factors
        stay differentiable (the tuning plant's design, :func:`harpy_jax.tune.plant.realise`)."""
        ds = chord_scale - 1.0
        dx_ac = -AC_FROM_HALF_CHORD * chord * ds  # x_sh − x_ac with x_ac = c s / 4
        dx_ref = -(0.5 - pitch_axis) * chord * ds  # x_sh − x_ref with x_ref = (½ − pitch_axis) c s
        zero = jnp.zeros_like(dx_ac)
        return eqx.tree_at(
            lambda t: (t.gj, t.sc_from_ac, t.sc_from_ref), self,
            (self.gj * stiffness_scale, self.sc_from_ac + jnp.stack([dx_ac, zero], -1),
             self.sc_from_ref + jnp.stack([dx_ref, zero], -1)),
        )

    @staticmethod
    def chord_axes(theta: Float[Array, "blade sec"]):
        """(e_x, e_y) of the chord frame in frame 4, (blade, sec, 3) each, θ towards feather."""
        c, s = jnp.cos(theta), jnp.sin(theta)
        z = jnp.zeros_like(c)
        return jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1)

    def moment_per_length(self, theta, chord, v_rel, cm, f4, rho, axes=None) -> Float[Array, "blade sec"]:
        """m_θ [N m/m] towards feather about the shear centre, (blade, sec).

        Args:
            theta: pitch + twist + elastic twist [rad], (blade, sec).
            chord: [m], (sec,). v_rel: relative speed in the section plane [m/s], (blade, sec).
            cm: moment coefficient about c/4, nose-up positive [-], (blade, sec).
            f4: aerodynamic force per length in frame 4 [N/m], (blade, sec, 3).
            rho: air density [kg/m³].
            axes: :meth:`chord_axes` of ``theta`` if already computed.
        """
        e_x, e_y = self.chord_axes(theta) if axes is None else axes
        # Δ = AC − SC = −sc_from_ac, in frame 4
        d4 = -(self.sc_from_ac[None, :, 0, None] * e_x + self.sc_from_ac[None, :, 1, None] * e_y)
        m_force_z = d4[..., 0] * f4[..., 1] - d4[..., 1] * f4[..., 0]
        m_cm_z = cm * (0.5 * rho) * v_rel * v_rel * (chord * chord)[None, :]
        return -(m_cm_z + m_force_z)

    def _to_tip3(self, v):
        """∫_r^R v ds for v (blade, sec, 3)."""
        return jnp.swapaxes(jnp.matmul(jnp.swapaxes(v, -1, -2), self.to_tip), -1, -2)

    def torque(self, m_theta, theta, r4, f4, axes=None) -> Float[Array, "blade sec"]:
        """The torque carried at each section towards feather [N m], (blade, sec)."""
        t = jnp.matmul(m_theta, self.to_tip)
        if not self.geometric:
            return t
        e_x, e_y = self.chord_axes(theta) if axes is None else axes
        p = r4 + self.sc_from_ref[None, :, 0, None] * e_x + self.sc_from_ref[None, :, 1, None] * e_y
        tangent = jnp.einsum("ts,bsk->btk", self.ddz, r4)
        tangent = tangent / jnp.sqrt(jnp.sum(tangent * tangent, -1, keepdims=True))
        a = self._to_tip3(jnp.cross(p, f4))
        b = self._to_tip3(f4)
        return t - jnp.sum(tangent * (a - jnp.cross(p, b)), -1)

    def twist_of_torque(self, torque) -> Float[Array, "blade sec"]:
        """θ_el(r) = ∫_0^r T / GJ ds [rad], (blade, sec)."""
        return jnp.matmul(torque / self.gj[None, :], self.from_root)

    def elastic_twist(self, theta, chord, v_rel, cm, f4, r4, rho) -> Float[Array, "blade sec"]:
        """θ_el [rad] towards feather for the section loads (arguments of
        :meth:`moment_per_length`; ``r4`` the sections' positions in frame 4 [m])."""
        axes = self.chord_axes(theta)
        m = self.moment_per_length(theta, chord, v_rel, cm, f4, rho, axes)
        return self.twist_of_torque(self.torque(m, theta, r4, f4, axes))
