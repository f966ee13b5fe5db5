"""The static turbine model: what a turbine *is* (geometry, polars, structure, masses, control data).

Everything here is an :class:`equinox.Module`, so a turbine is a pytree: arrays are leaves (and can
be differentiated, vmapped or tuned with ``eqx.partition``); integers and names that fix a shape or
a branch are static fields. All quantities are SI with angles in radians; conversions happen only in
the readers (:mod:`harpy_jax.io`).

Frames follow the thesis (chapter 2): O0 inertial at the tower base (y downwind along the
un-yawed shaft, z pointing down so the tower top is at z = −h_t, x lateral), O1 tower top, O2 nacelle (tilted), O3 shaft tip (rotating), O4 blade root (coned).
In O4 the blade axis is z (root to tip), x is edgewise-ish and y flapwise-ish, as in the thesis.

The loader :func:`harpy_jax.load_turbine` builds a :class:`Turbine` from a turbine folder
(see ``turbines/README.md`` for the format).
"""

from __future__ import annotations

import equinox as eqx
from jaxtyping import Array, Float


class Rotor(eqx.Module):
    """Rotor layout.

    Attributes:
        n_blades: number of blades [-] (static).
        hub_radius: blade root distance from the rotor axis [m].
        tip_radius: rotor radius [m].
        tilt: shaft tilt, positive nose up [rad].
        cone: blade cone (precone); the sign follows the thesis (positive tilts the blades upwind
            away from the tower when the turbine is upwind) [rad].
        overhang: horizontal distance from the tower axis to the rotor centre [m].
        shaft_length: length s_l from the tower top (O1) to the shaft tip / rotor centre (O3) [m].
        hub_height: height of the rotor centre above the ground [m].
        tower_height: height of the tower top (O1) above the ground [m].
        clockwise: True when the rotor turns clockwise seen from upwind (static).
    """

    n_blades: int = eqx.field(static=True)
    hub_radius: Float[Array, ""]
    tip_radius: Float[Array, ""]
    tilt: Float[Array, ""]
    cone: Float[Array, ""]
    overhang: Float[Array, ""]
    shaft_length: Float[Array, ""]
    hub_height: Float[Array, ""]
    tower_height: Float[Array, ""]
    clockwise: bool = eqx.field(static=True, default=True)


class Planform(eqx.Module):
    """Blade planform at the aerodynamic sections (the ae sections for a HAWC2-converted turbine).

    Each section is placed by a reference point on its chord line: the point at ``pitch_axis`` ×
    chord aft of the leading edge lies at (``sweep``, ``prebend``, ``span``) in frame 4. A
    HAWC2-converted turbine takes as reference point the chord line's crossing of frame 4's y–z
    plane (through the pitch axis), so ``sweep`` = 0, ``pitch_axis`` is the pitch axis's chordwise
    position (0.5 at the root, 0.35 outboard for the DTU 10 MW) and ``prebend`` its flapwise offset,
    as in the thesis's planform tables (``turbines/README.md``).

    Attributes:
        span: distance along the blade axis (frame 4 z) from the blade root [m], strictly increasing.
        chord: chord [m].
        twist: aerodynamic twist β, positive towards feather (leading edge turned upwind), so that
            α = φ − (θ_p + β) as thesis eq. 3.57; this is minus HAWC2's c2_def twist [rad].
        rel_thickness: relative thickness t/c [-] (0.241 for 24.1 %).
        pitch_axis: chordwise position of the reference point, fraction of chord from the leading
            edge [-].
        prebend: reference point's offset along frame 4 y (flapwise, positive downwind; the DTU
            10 MW is pre-bent upwind, negative) [m].
        sweep: reference point's offset along frame 4 x (edgewise) [m].
    """

    span: Float[Array, " sec"]
    chord: Float[Array, " sec"]
    twist: Float[Array, " sec"]
    rel_thickness: Float[Array, " sec"]
    pitch_axis: Float[Array, " sec"]
    prebend: Float[Array, " sec"]
    sweep: Float[Array, " sec"]


class Polars(eqx.Module):
    """Airfoil polars on one common angle-of-attack grid, one row per relative thickness.

    Attributes:
        alpha: angle of attack grid, −π…π, strictly increasing [rad].
        rel_thickness: relative thickness of each polar set, strictly increasing [-].
        cl, cd, cm: coefficients [-], shape (set, aoa).
    """

    alpha: Float[Array, " aoa"]
    rel_thickness: Float[Array, " set"]
    cl: Float[Array, "set aoa"]
    cd: Float[Array, "set aoa"]
    cm: Float[Array, "set aoa"]


class BladeStructure(eqx.Module):
    """Blade cross-section properties along the structural stations (HAWC2 st columns, SI).

    Offsets (x_*, y_*) are in the section's local frame (HAWC2 c2 coordinates), [m].

    Attributes:
        span: station position along the blade axis from the root [m], strictly increasing.
        mass: mass per length [kg/m].
        ei_flap: flapwise bending stiffness E·I_x (about the section's chordwise axis) [N m²].
        ei_edge: edgewise bending stiffness E·I_y [N m²].
        gj: torsional stiffness G·I_p [N m²].
        ea: axial stiffness E·A [N].
        structural_twist: angle from the chord (c2) frame to the principal bending axes, right-handed
            about the blade axis z (HAWC2 st 'pitch', same sign) [rad].
        x_cg, y_cg: centre of mass offsets [m].
        x_e, y_e: elastic centre offsets [m].
        x_sh, y_sh: shear centre offsets [m].
        ri_x, ri_y: radii of gyration [m].
        chord_twist: twist of the chord (c2) frame at the stations, the convention of
            :attr:`Planform.twist` (positive towards feather) [rad]. Added (not in the first
            contract) so that a modal solver given only the structure can place the principal
            axes in frame 4: their right-handed angle about z is ``structural_twist −
            chord_twist``. None when unknown (a hand-built structure).
        ga_x, ga_y: shear stiffness k_x·G·A, k_y·G·A along the principal bending axes (HAWC2 st),
            for Timoshenko beam elements in the modal solver [N]. None when unknown.
    """

    span: Float[Array, " sta"]
    mass: Float[Array, " sta"]
    ei_flap: Float[Array, " sta"]
    ei_edge: Float[Array, " sta"]
    gj: Float[Array, " sta"]
    ea: Float[Array, " sta"]
    structural_twist: Float[Array, " sta"]
    x_cg: Float[Array, " sta"]
    y_cg: Float[Array, " sta"]
    x_e: Float[Array, " sta"]
    y_e: Float[Array, " sta"]
    x_sh: Float[Array, " sta"]
    y_sh: Float[Array, " sta"]
    ri_x: Float[Array, " sta"]
    ri_y: Float[Array, " sta"]
    chord_twist: Float[Array, " sta"] | None = None
    ga_x: Float[Array, " sta"] | None = None
    ga_y: Float[Array, " sta"] | None = None


class NacelleTower(eqx.Module):
    """Nacelle, hub and the thesis's equivalent tower-top and shaft springs (§2.5).

    Attributes:
        nacelle_mass, hub_mass: [kg].
        nacelle_inertia_tilt, nacelle_inertia_yaw, nacelle_inertia_roll: nacelle inertias about the
            tilt (frame 1 x), yaw (z) and lateral/roll axes [kg m²].
        hub_inertia: hub inertia about the shaft axis [kg m²].
        k_tx, k_ty: tower-top translational stiffness fore-aft (x) and side-side (y) [N/m].
        g_tx: tower-top tilt rotational stiffness [N m/rad].
        g_tz: tower-top yaw (torsion) stiffness [N m/rad].
        g_sy: shaft torsional stiffness [N m/rad].
    """

    nacelle_mass: Float[Array, ""]
    hub_mass: Float[Array, ""]
    nacelle_inertia_tilt: Float[Array, ""]
    nacelle_inertia_yaw: Float[Array, ""]
    nacelle_inertia_roll: Float[Array, ""]
    hub_inertia: Float[Array, ""]
    k_tx: Float[Array, ""]
    k_ty: Float[Array, ""]
    g_tx: Float[Array, ""]
    g_tz: Float[Array, ""]
    g_sy: Float[Array, ""]


class Tower(eqx.Module):
    """The tower as the wind sees it: its radius along its height, for the potential-flow tower
    shadow (:class:`harpy_jax.wind.TowerShadow`). The tower axis is frame 0's z axis.

    Attributes:
        height: stations, height above the tower base (the ground) along the tower axis [m],
            strictly increasing, at least two.
        radius: outer tower radius at those heights [m] (HAWC2 ``tower_shadow_potential_2``
            radius, or half the ``aerodrag`` diameter), linear in between.
    """

    height: Float[Array, " sta"]
    radius: Float[Array, " sta"]


class Drivetrain(eqx.Module):
    """Drivetrain.

    Attributes:
        gearbox_ratio: generator speed / rotor speed [-].
        generator_inertia: generator inertia about its own (high-speed) shaft [kg m²].
        efficiency: generator (electrical) efficiency [-].
    """

    gearbox_ratio: Float[Array, ""]
    generator_inertia: Float[Array, ""]
    efficiency: Float[Array, ""]


class ControllerData(eqx.Module):
    """Controller data the turbine comes with (DTU 10 MW: WT_general_properties.xlsx, 'Control').

    Attributes:
        rated_power: rated electrical power [W].
        rated_rotor_speed: [rad/s].
        min_rotor_speed: [rad/s].
        min_pitch, max_pitch: pitch limits [rad].
        max_pitch_rate: [rad/s].
        kp: proportional pitch gain [rad/(rad/s)] as given.
        ki: integral pitch gain [rad/rad] as given.
        kk: gain-scheduling pitch angle (pitch at which the gain halves) [rad].
    """

    rated_power: Float[Array, ""]
    rated_rotor_speed: Float[Array, ""]
    min_rotor_speed: Float[Array, ""]
    min_pitch: Float[Array, ""]
    max_pitch: Float[Array, ""]
    max_pitch_rate: Float[Array, ""]
    kp: Float[Array, ""]
    ki: Float[Array, ""]
    kk: Float[Array, ""]


class Turbine(eqx.Module):
    """A whole turbine: the static model that every simulation reads.

    ``tower`` is None for a turbine folder without a tower table (no tower shadow possible).
    """

    name: str = eqx.field(static=True)
    rotor: Rotor
    planform: Planform
    polars: Polars
    structure: BladeStructure
    nacelle: NacelleTower
    drivetrain: Drivetrain
    controller: ControllerData
    tower: Tower | None = None
