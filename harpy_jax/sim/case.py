"""Load cases: what to simulate, read strictly from a TOML case file or built in.

A case file (all keys optional; SI units, angles in radians unless the key ends in ``_deg``)::

    name = "my case"
    turbine = "dtu_10mw"          # a built-in turbine or a path to a turbine folder
    duration = 100.0              # simulated time [s]
    dt = 0.02                     # time step [s]
    integrator = "rk4"            # "rk4" (explicit) | "newmark" (implicit Newmark-β, for stiff structures)

    [newmark]                     # only with integrator = "newmark"
    gamma = 0.5                   # γ (0.5: no numerical damping; > 0.5 damps high frequencies)
    beta = 0.25                   # β (default 0.25 for γ = 0.5, else (γ + 0.5)²/4); needs β >= γ/2
    iterations = 4                # modified-Newton corrections per step (fixed)

    [wind]
    kind = "uniform"              # "uniform" | "shear" (steady), "step" | "ramp" (time series)
    speed = 8.0                   # hub-height wind speed [m/s] (uniform, shear)
    yaw_deg = 0.0                 # wind direction relative to the rotor axis, about z0 [deg]
    shear_exponent = 0.0          # power-law shear α (thesis 5.1); 0 = uniform (any kind)
    tower_shadow = "none"         # "none" | "potential": the tower's potential flow (harpy_jax.wind.TowerShadow;
                                  #   needs the turbine's tower table)
    # kind = "step": times = [0.0, 50.0, 100.0], speeds = [8.0, 9.0, 10.0]
    #   (speeds[i] from times[i] on; speeds[0] before times[0])
    # kind = "ramp": start_speed = 8.0, end_speed = 20.0, start_time = 10.0, end_time = 110.0
    #   (linear between the times, constant outside)

    [control]
    controller = "none"           # "none": Ω and pitch prescribed by [operation];
                                  # "dtu_10mw": free rotor + VariableSpeedPitchController.from_turbine
                                  # (WT_general_properties.xlsx: KP 1.5, KI 0.64, KK 14°, 8°/s, λ 7.5, C_P 0.4679)
    constant_power = false        # region 3 at constant power (else constant torque)
    tsr_opt = 7.5                 # λ_opt and C_P,opt of K (3.99)
    cp_opt = 0.4679
    torque_frequency_hz = 0.05    # torque PI from a natural frequency and damping (3.106-3.107)
    torque_damping = 0.7
    pitch_frequency_hz = 0.06     # if given (or pitch_damping): pitch gains and schedule tuned from the
    pitch_damping = 0.7           #   steady BEM (from_design, appendix D) instead of the xlsx KP, KI, KK
    pitch_kp = 1.5                # or override the gains directly [rad/(rad/s)], [rad/rad]
    pitch_ki = 0.64
    filter_frequency_hz = 0.4     # speed low-pass corner

    [operation]
    rotor_speed = 0.673           # [rad/s], or {time = [...], value = [...]} (a time series)
    pitch_deg = 0.0               # [deg],  or {time = [...], value = [...]} in degrees

    [geometry]                    # overrides of the turbine's geometry
    tilt_deg = 5.0
    cone_deg = 2.5

    [aero]
    dynamic_inflow = true         # Øye's dynamic inflow (else quasi-steady)
    inflow_model = "blade"        # "blade": filters follow the sections (thesis); "grid": fixed polar grid (HAWC2)
    dynamic_stall = true          # Øye's dynamic stall (else static polars)
    tip_loss = true
    glauert = true
    skew = true
    induction = "thesis"          # "thesis": yawed momentum + Glauert (3.80-3.84); "hawc2": HAWC2's a(C_T)
                                  #   polynomial on the local C_T, normal to the rotor (Madsen et al. 2020);
                                  #   "hawc2_yaw": "hawc2" with Madsen's reduction of a in yaw

    [structure]
    flexible = false
    lock_stiff_dofs = true        # lock DOFs too stiff for an explicit step (ω dt > 1); false keeps
                                  #   all DOFs active (use with integrator = "newmark")
    damping_ratio = 0.005         # modal structural damping ratio ζ of every active DOF (2 ζ ω_i M_ii);
                                  #   0 disregards the structural dissipation (the thesis's case 2.1)
    # torsion = true              # quasi-static blade torsion (elastic twist under the aerodynamic
                                  #   torque); when omitted: true when flexible, false when rigid

    [output]
    spanwise_times = [100.0]      # times [s] at which spanwise α, φ, lift, ... are kept

Unknown keys, wrong types and bad values raise :class:`harpy_jax.InputError` naming the file and
the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._errors import InputError, check_keys, read_toml

_SECTIONS = {
    "": {"name", "turbine", "duration", "dt", "description", "wind", "operation", "geometry",
         "aero", "structure", "output", "control", "integrator", "newmark"},
    "wind": {"kind", "speed", "yaw", "yaw_deg", "shear_exponent", "times", "speeds", "start_speed",
             "end_speed", "start_time", "end_time", "tower_shadow"},
    "control": {"controller", "constant_power", "tsr_opt", "cp_opt", "torque_frequency_hz", "torque_damping",
                "pitch_frequency_hz", "pitch_damping", "pitch_kp", "pitch_ki", "filter_frequency_hz"},
    "operation": {"rotor_speed", "rotor_speed_rpm", "pitch", "pitch_deg"},
    "geometry": {"tilt", "tilt_deg", "cone", "cone_deg"},
    "aero": {"dynamic_inflow", "dynamic_stall", "tip_loss", "glauert", "skew", "inflow_model", "induction"},
    "structure": {"flexible", "lock_stiff_dofs", "torsion", "damping_ratio"},
    "newmark": {"gamma", "beta", "iterations"},
    "output": {"spanwise_times"},
}


@dataclass(frozen=True)
class Case:
    """One load case (host-side description; :func:`harpy_jax.simulate` builds the pytrees).

    Attributes:
        name: label.
        turbine: built-in turbine name or path.
        duration: simulated time [s].
        dt: time step [s].
        wind_speed: hub-height wind speed [m/s].
        wind_yaw: wind direction relative to the un-yawed rotor axis, about z0 [rad]. (The
            thesis's θ_yaw = −15° of case 1.3 yaws the *rotor*; the wind then comes from the right
            seen from the nacelle looking upwind, i.e. ``wind_yaw = +15°`` here, HAWC2's +15°.)
        shear_exponent: power-law shear exponent α (5.1); 0 gives a uniform wind.
        tower_shadow: ``"none"`` or ``"potential"``: the wind with the tower's potential flow
            added (:class:`harpy_jax.wind.TowerShadow`, the turbine's tower table).
        rotor_speed: Ω [rad/s], a number or a (times, values) pair.
        pitch: θ_p [rad], a number or a (times, values) pair.
        tilt, cone: geometry overrides [rad] (None: the turbine's own).
        dynamic_inflow, dynamic_stall, tip_loss, glauert, skew: model switches.
        inflow_model: "blade" (Øye's filters following the blade sections, the thesis) or "grid"
            (on a fixed polar grid interpolated to the blades, HAWC2's way).
        induction: the quasi-steady induction (:data:`harpy_jax.aero.unsteady_bem.INDUCTIONS`):
            "thesis" (yawed momentum theory with Glauert's correction, 3.80–3.84, the default),
            "hawc2" (HAWC2's a(C_T) polynomial, :func:`harpy_jax.aero.unsteady_bem.hawc2_induced_velocity`;
            ``glauert`` is then ignored) or "hawc2_yaw" (with Madsen et al.'s reduction in yaw).
        flexible: couple the flexible structure (needs the generated structural model).
        spanwise_times: times [s] at which spanwise channels are kept.
        description: free text.
        wind_series: None (steady wind ``wind_speed``) or ``(times, speeds, hold)``: the hub-height
            speed as a time series, piecewise constant (``hold``, a step wind) or linear (a ramp).
        control: "none" (Ω and pitch prescribed) or "dtu_10mw" (free rotor, controller
            :meth:`VariableSpeedPitchController.from_turbine` with the DTU 10 MW defaults).
        control_options: ``(key, value)`` pairs of the ``[control]`` table (module docstring).
        integrator: "rk4" (explicit, :func:`harpy_jax.sim.model.step`) or "newmark" (implicit
            Newmark-β, :mod:`harpy_jax.sim.newmark`).
        newmark_gamma, newmark_beta, newmark_iterations: the Newmark options (β None: ¼ for
            γ = ½, else (γ + ½)²/4).
        lock_stiff_dofs: lock the structural DOFs too stiff for an explicit step (ω dt > 1,
            :func:`harpy_jax.sim.structure.flexible_kinematics`); False keeps all active.
        damping_ratio: the modal structural damping ratio ζ added to every active structural DOF
            (``[structure] damping_ratio``, default 0.005; :func:`harpy_jax.sim.structure.flexible_kinematics`).
        torsion: the blades' quasi-static elastic twist under their aerodynamic torque
            (:mod:`harpy_jax.sim.torsion`; ``[structure] torsion``); None (default): on with the
            flexible structure, off for the rigid turbine (experiments/015 and 003: with it the
            flexible DTU 10 MW is closer to HAWCStab2's flexible .pwr — above-rated pitch within
            0.2° instead of 0.6–0.9° high, 7–11 m/s thrust within 1 % instead of +1.8–4 % —
            for ~15 % more time per step).
    """

    name: str = "case"
    turbine: str = "dtu_10mw"
    duration: float = 100.0
    dt: float = 0.02
    wind_speed: float = 8.0
    wind_yaw: float = 0.0
    shear_exponent: float = 0.0
    tower_shadow: str = "none"
    rotor_speed: float | tuple = 0.673
    pitch: float | tuple = 0.0
    tilt: float | None = None
    cone: float | None = None
    dynamic_inflow: bool = True
    dynamic_stall: bool = True
    tip_loss: bool = True
    glauert: bool = True
    skew: bool = True
    inflow_model: str = "blade"
    induction: str = "thesis"
    flexible: bool = False
    spanwise_times: tuple = field(default_factory=tuple)
    description: str = ""
    wind_series: tuple | None = None
    control: str = "none"
    control_options: tuple = ()
    integrator: str = "rk4"
    newmark_gamma: float = 0.5
    newmark_beta: float | None = None
    newmark_iterations: int = 4
    lock_stiff_dofs: bool = True
    torsion: bool | None = None
    damping_ratio: float = 0.005

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def with_torsion(self) -> bool:
        """Whether the blades twist (``torsion``, or by default: ``flexible``)."""
        return self.flexible if self.torsion is None else bool(self.torsion)

    def replace(self, **kw) -> "Case":
        return dataclasses.replace(self, **kw)

    def scheme(self):
        """``"rk4"`` or the :class:`~harpy_jax.sim.newmark.Newmark` options of this case."""
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"Case.integrator: expected one of {list(INTEGRATORS)}, got {self.integrator!r}")
        if self.integrator == "rk4":
            return "rk4"
        from .newmark import Newmark

        if self.newmark_beta is None:
            if self.newmark_gamma == 0.5:
                return Newmark(gamma=0.5, beta=0.25, n_iter=self.newmark_iterations)
            return Newmark.damped(self.newmark_gamma, n_iter=self.newmark_iterations)
        return Newmark(beta=self.newmark_beta, gamma=self.newmark_gamma, n_iter=self.newmark_iterations)


_DEG = math.pi / 180.0

CONTROLLERS = ("none", "dtu_10mw")
INTEGRATORS = ("rk4", "newmark")
TOWER_SHADOWS = ("none", "potential")

# Table 51 of the thesis: 8 m/s, Ω = 0.673 rad/s, pitch 0, dynamic inflow and stall on.
THESIS_CASES: dict[str, dict] = {
    "1.0": dict(tilt=0.0, cone=0.0, description="no yaw, tilt, cone or shear"),
    "1.1": dict(tilt=0.0, cone=2.5 * _DEG, description="cone 2.5 deg"),
    "1.2": dict(tilt=5.0 * _DEG, cone=2.5 * _DEG, description="tilt 5 deg, cone 2.5 deg"),
    "1.3": dict(tilt=5.0 * _DEG, cone=2.5 * _DEG, wind_yaw=15.0 * _DEG,
                description="rotor yawed -15 deg (wind from the right, HAWC2 +15 deg), tilt 5, cone 2.5"),
    "1.4": dict(tilt=5.0 * _DEG, cone=2.5 * _DEG, shear_exponent=0.2,
                description="tilt 5 deg, cone 2.5 deg, power-law shear 0.2"),
    "2.0": dict(tilt=5.0 * _DEG, cone=2.5 * _DEG, shear_exponent=0.2, flexible=True,
                description="as 1.4 with the flexible structure"),
}


def thesis_case(case_id: str, /, **overrides) -> Case:
    """A load case of the thesis's table 51 (``"1.0"`` … ``"2.0"``); ``overrides`` may rename it."""
    if case_id not in THESIS_CASES:
        raise KeyError(f"unknown thesis case {case_id!r}; known: {', '.join(THESIS_CASES)}")
    kw = dict(name=f"thesis {case_id}", wind_speed=8.0, rotor_speed=0.673, pitch=0.0)
    kw.update(THESIS_CASES[case_id])
    kw.update(overrides)
    return Case(**kw)


def _number(path, key, value, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(path, key, "a number", value)
    v = float(value)
    if not math.isfinite(v):
        raise InputError(path, key, "a finite number", value)
    if positive and v <= 0:
        raise InputError(path, key, "a number > 0", value)
    if nonneg and v < 0:
        raise InputError(path, key, "a number >= 0", value)
    return v


def _signal(path, key, value, scale):
    """A number or a {time = [...], value = [...]} table, scaled to SI."""
    if isinstance(value, dict):
        extra = set(value) - {"time", "value"}
        if extra or "time" not in value or "value" not in value:
            raise InputError(path, key, "a number or a table {time = [...], value = [...]}", value)
        times = value["time"]
        vals = value["value"]
        if not isinstance(times, list) or not isinstance(vals, list) or len(times) != len(vals) or not times:
            raise InputError(path, f"{key}.time/value", "two lists of the same non-zero length", value)
        t = [_number(path, f"{key}.time", x) for x in times]
        if any(b <= a for a, b in zip(t, t[1:])):
            raise InputError(path, f"{key}.time", "strictly increasing times", times)
        v = [_number(path, f"{key}.value", x) * scale for x in vals]
        return (tuple(t), tuple(v))
    return _number(path, key, value) * scale


def _angle(path, table, section, key, scale_rad=1.0):
    """Read ``key`` (radians) or ``key_deg`` (degrees) from ``table``; None if neither."""
    name = f"{section}.{key}" if section else key
    if key in table and f"{key}_deg" in table:
        raise InputError(path, name, f"either '{key}' [rad] or '{key}_deg' [deg], not both")
    if key in table:
        return _number(path, name, table[key])
    if f"{key}_deg" in table:
        return _number(path, f"{name}_deg", table[f"{key}_deg"]) * _DEG
    return None


def _bool(path, key, value) -> bool:
    if not isinstance(value, bool):
        raise InputError(path, key, "true or false", value)
    return value


def read_case(path: str | Path) -> Case:
    """Read a TOML case file strictly (see the module docstring for the fields)."""
    path = Path(path)
    data = read_toml(path, "an existing TOML case file")
    check_keys(path, data, _SECTIONS)
    kw: dict = {}
    for key in ("name", "turbine", "description"):
        if key in data:
            if not isinstance(data[key], str):
                raise InputError(path, key, "a string", data[key])
            kw[key] = data[key]
    if "duration" in data:
        kw["duration"] = _number(path, "duration", data["duration"], positive=True)
    if "dt" in data:
        kw["dt"] = _number(path, "dt", data["dt"], positive=True)
    wind = data.get("wind", {})
    kind = wind.get("kind", "uniform")
    kinds = {"uniform": {"speed"}, "shear": {"speed"}, "step": {"times", "speeds"},
             "ramp": {"start_speed", "end_speed", "start_time", "end_time"}}
    if kind not in kinds:
        raise InputError(path, "wind.kind", "'uniform', 'shear', 'step' or 'ramp'", kind)
    for key in set().union(*kinds.values()) - kinds[kind]:
        if key in wind:
            raise InputError(path, f"wind.{key}", f"absent for kind = {kind!r} (keys: {sorted(kinds[kind])})", wind[key])
    if kind in ("step", "ramp"):
        for key in sorted(kinds[kind]):
            if key not in wind:
                raise InputError(path, f"wind.{key}", f"given for kind = {kind!r}")
    if "speed" in wind:
        kw["wind_speed"] = _number(path, "wind.speed", wind["speed"], positive=True)
    if kind == "step":
        times, speeds = wind["times"], wind["speeds"]
        if not isinstance(times, list) or not isinstance(speeds, list) or len(times) != len(speeds) or not times:
            raise InputError(path, "wind.times/speeds", "two lists of the same non-zero length", (times, speeds))
        t = tuple(_number(path, "wind.times", x) for x in times)
        if any(b <= a for a, b in zip(t, t[1:])):
            raise InputError(path, "wind.times", "strictly increasing times", times)
        v = tuple(_number(path, "wind.speeds", x, positive=True) for x in speeds)
        kw["wind_series"] = (t, v, True)
        kw["wind_speed"] = v[0]
    if kind == "ramp":
        v0 = _number(path, "wind.start_speed", wind["start_speed"], positive=True)
        v1 = _number(path, "wind.end_speed", wind["end_speed"], positive=True)
        t0 = _number(path, "wind.start_time", wind["start_time"], nonneg=True)
        t1 = _number(path, "wind.end_time", wind["end_time"])
        if t1 <= t0:
            raise InputError(path, "wind.end_time", f"a time after start_time = {t0}", t1)
        kw["wind_series"] = ((t0, t1), (v0, v1), False)
        kw["wind_speed"] = v0
    yaw = _angle(path, wind, "wind", "yaw")
    if yaw is not None:
        kw["wind_yaw"] = yaw
    if "shear_exponent" in wind:
        kw["shear_exponent"] = _number(path, "wind.shear_exponent", wind["shear_exponent"], nonneg=True)
    if "tower_shadow" in wind:
        if wind["tower_shadow"] not in TOWER_SHADOWS:
            raise InputError(path, "wind.tower_shadow", f"one of {list(TOWER_SHADOWS)}", wind["tower_shadow"])
        kw["tower_shadow"] = wind["tower_shadow"]
    op = data.get("operation", {})
    if "rotor_speed" in op and "rotor_speed_rpm" in op:
        raise InputError(path, "operation.rotor_speed", "either 'rotor_speed' [rad/s] or 'rotor_speed_rpm'")
    if "rotor_speed" in op:
        kw["rotor_speed"] = _signal(path, "operation.rotor_speed", op["rotor_speed"], 1.0)
    if "rotor_speed_rpm" in op:
        kw["rotor_speed"] = _signal(path, "operation.rotor_speed_rpm", op["rotor_speed_rpm"], math.pi / 30.0)
    if "pitch" in op and "pitch_deg" in op:
        raise InputError(path, "operation.pitch", "either 'pitch' [rad] or 'pitch_deg' [deg], not both")
    if "pitch" in op:
        kw["pitch"] = _signal(path, "operation.pitch", op["pitch"], 1.0)
    if "pitch_deg" in op:
        kw["pitch"] = _signal(path, "operation.pitch_deg", op["pitch_deg"], _DEG)
    geo = data.get("geometry", {})
    for key in ("tilt", "cone"):
        v = _angle(path, geo, "geometry", key)
        if v is not None:
            kw[key] = v
    for key, value in data.get("aero", {}).items():
        if key == "inflow_model":
            if value not in ("blade", "grid"):
                raise InputError(path, "aero.inflow_model", "'blade' or 'grid'", value)
            kw[key] = value
            continue
        if key == "induction":
            from ..aero.unsteady_bem import INDUCTIONS

            if value not in INDUCTIONS:
                raise InputError(path, "aero.induction", " or ".join(repr(x) for x in INDUCTIONS), value)
            kw[key] = value
            continue
        kw[key] = _bool(path, f"aero.{key}", value)
    for key in ("flexible", "lock_stiff_dofs", "torsion"):
        if key in data.get("structure", {}):
            kw[key] = _bool(path, f"structure.{key}", data["structure"][key])
    if "damping_ratio" in data.get("structure", {}):
        zeta = _number(path, "structure.damping_ratio", data["structure"]["damping_ratio"])
        if not 0.0 <= zeta < 1.0:
            raise InputError(path, "structure.damping_ratio", "a damping ratio in [0, 1)", zeta)
        kw["damping_ratio"] = zeta
    if "integrator" in data:
        if data["integrator"] not in INTEGRATORS:
            raise InputError(path, "integrator", f"one of {list(INTEGRATORS)}", data["integrator"])
        kw["integrator"] = data["integrator"]
    nm = data.get("newmark", {})
    if nm and kw.get("integrator", "rk4") != "newmark":
        raise InputError(path, "integrator", "'newmark' for the [newmark] options", kw.get("integrator", "rk4"))
    if "gamma" in nm:
        kw["newmark_gamma"] = _number(path, "newmark.gamma", nm["gamma"])
    if "beta" in nm:
        kw["newmark_beta"] = _number(path, "newmark.beta", nm["beta"])
    if "iterations" in nm:
        it = nm["iterations"]
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            raise InputError(path, "newmark.iterations", "an integer >= 1", it)
        kw["newmark_iterations"] = it
    out = data.get("output", {})
    if "spanwise_times" in out:
        times = out["spanwise_times"]
        if not isinstance(times, list):
            raise InputError(path, "output.spanwise_times", "a list of times [s]", times)
        kw["spanwise_times"] = tuple(_number(path, "output.spanwise_times", x, nonneg=True) for x in times)
    ctl = data.get("control", {})
    if "controller" in ctl:
        if ctl["controller"] not in CONTROLLERS:
            raise InputError(path, "control.controller", f"one of {list(CONTROLLERS)}", ctl["controller"])
        kw["control"] = ctl["controller"]
    opts = []
    for key, value in ctl.items():
        if key == "controller":
            continue
        if key == "constant_power":
            opts.append((key, _bool(path, "control.constant_power", value)))
        else:
            opts.append((key, _number(path, f"control.{key}", value, positive=key != "pitch_ki" and key != "pitch_kp",
                                      nonneg=True)))
    if opts and kw.get("control", "none") == "none":
        raise InputError(path, "control.controller", "a controller (e.g. 'dtu_10mw') for the other [control] keys",
                         "none")
    kw["control_options"] = tuple(opts)
    case = Case(**kw)
    if case.newmark_gamma < 0.5:
        raise InputError(path, "newmark.gamma", "a number >= 0.5 (unconditionally stable)", case.newmark_gamma)
    if case.newmark_beta is not None and not 0.5 * case.newmark_gamma <= case.newmark_beta <= 1.0:
        raise InputError(path, "newmark.beta", f"gamma/2 <= beta <= 1 (unconditionally stable; gamma = "
                         f"{case.newmark_gamma})", case.newmark_beta)
    if case.n_steps < 1:
        raise InputError(path, "duration", "at least one time step (duration >= dt)", case.duration)
    for t in case.spanwise_times:
        if t > case.duration:
            raise InputError(path, "output.spanwise_times", f"times within the duration {case.duration} s", t)
    return case
