"""The one generic time loop (STYLE 5): ``lax.scan`` over :func:`harpy_jax.sim.model.step`.

* :func:`build` turns a turbine and a :class:`~harpy_jax.sim.case.Case` into the static
  :class:`SimModel` and the :class:`Operation` pytree.
* :func:`run` is pure and jit/vmap/grad-friendly: ``(model, state0, op, n_steps) -> (state, outputs,
  snapshots)``; it records every output channel at every step and the spanwise channels at the
  requested steps (kept in the scan's carry, so memory does not grow with the run).
* :func:`simulate` is the user-facing driver: it runs the scan in chunks (one compiled chunk
  function, a tqdm bar for long runs), stops at the first non-finite output and returns a
  :class:`SimResult` with named channels and units. :func:`iter_simulate` yields the chunks so a
  caller (``harpy run``) can write what was computed before a failure propagates.
* :func:`batch_runner` runs a function of one case over a batch of cases (``vmap``), optionally
  split over several devices (the host's cores: :func:`host_devices`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..aero.polars import section_polars, with_lookup_tables
from ..aero.unsteady_bem import UnsteadyBEM
from ..turbine import Turbine
from ..wind import AbstractWind, PowerLawShear
from .case import Case
from .model import Operation, Schedule, ScheduledShear, SimModel, SimState, initial_state, step

# name -> (unit, dims after time, description)
CHANNELS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "azimuth": ("rad", (), "azimuth of blade 1 (0: pointing down, π: up), in [0, 2π)"),
    "rotor_speed": ("rad/s", (), "rotor speed Ω (free rotor with shaft torsion: generator speed / n_g)"),
    "pitch": ("rad", (), "collective pitch θ_p (applied)"),
    "generator_torque": ("N m", (), "generator torque Q_G on the high-speed shaft (free rotor)"),
    "generator_speed": ("rad/s", (), "generator speed n_g Ω (free rotor)"),
    "electrical_power": ("W", (), "electrical power Q_G n_g Ω (D.6; free rotor)"),
    "wind_speed": ("m/s", (), "hub-height free wind speed"),
    "aero_power": ("W", (), "aerodynamic power, shaft torque × Ω"),
    "thrust": ("N", (), "rotor thrust along the shaft axis"),
    "shaft_torque": ("N m", (), "aerodynamic torque about the shaft axis (driving positive)"),
    "cp": ("1", (), "power coefficient P / (½ ρ π R² V³); 0 in still air"),
    "ct": ("1", (), "thrust coefficient T / (½ ρ π R² V²); 0 in still air"),
    "root_mx": ("N m", ("blade",), "blade-root moment about x4 (flapwise bending), structural: aerodynamic + "
                "gravity + inertial loads outboard of the root (HAWC2 MomentMx Mbdy:blade1 nodenr:1; "
                "model.blade_root_moments)"),
    "root_my": ("N m", ("blade",), "blade-root moment about y4 (edgewise bending), structural: aerodynamic + "
                "gravity + inertial loads (model.blade_root_moments)"),
    "root_mx_aero": ("N m", ("blade",), "aerodynamic part of root_mx (−∫(z−z_root) f_y dz)"),
    "root_my_aero": ("N m", ("blade",), "aerodynamic part of root_my (∫(z−z_root) f_x dz)"),
    "tip_flap": ("m", ("blade",), "tip deflection along y4 (flapwise) from the undeformed blade"),
    "tip_edge": ("m", ("blade",), "tip deflection along x4 (edgewise) from the undeformed blade"),
    "tip_twist": ("rad", ("blade",), "elastic twist of the tip section towards feather (blade torsion, "
                  "case torsion = true; sim.torsion)"),
    "tower_top_x": ("m", (), "tower-top displacement along x0"),
    "tower_top_y": ("m", (), "tower-top displacement along y0"),
    "yaw_moment": ("N m", (), "aerodynamic moment about the vertical at the tower top (frame 0 z)"),
    "tilt_moment": ("N m", (), "aerodynamic moment about x0 at the tower top"),
    "skew_angle": ("rad", (), "wake skew angle χ (3.92)"),
    "skew_angle_burton": ("rad", (), "Burton's approximation (1 + 0.6 a) θ_yaw (3.93)"),
    "q": ("1", ("dof",), "generalised coordinates (empty while rigid)"),
    "qd": ("1/s", ("dof",), "generalised velocities (empty while rigid)"),
}

SPANWISE: dict[str, tuple[str, str]] = {
    "alpha": ("rad", "angle of attack (3.57)"),
    "phi": ("rad", "inflow angle (3.52)"),
    "lift": ("N/m", "lift per length (3.55)"),
    "drag": ("N/m", "drag per length (3.56)"),
    "a": ("1", "axial induction factor (3.83)"),
    "a_prime": ("1", "tangential induction factor"),
    "cl": ("1", "lift coefficient (dynamic stall)"),
    "cd": ("1", "drag coefficient"),
    "v_rel": ("m/s", "relative velocity in the section plane"),
    "f_x": ("N/m", "force per length along x4 (3.58)"),
    "f_y": ("N/m", "force per length along y4 (3.59)"),
    "elastic_twist": ("rad", "elastic twist towards feather (blade torsion; sim.torsion)"),
}


def _schedule(value, dtype) -> Schedule:
    if isinstance(value, tuple):
        t, v = value
        return Schedule(time=jnp.asarray(t, dtype), value=jnp.asarray(v, dtype))
    return Schedule.constant(value, dtype)


def bem_options(case: Case) -> UnsteadyBEM:
    """The unsteady-BEM options a case asks for."""
    from ..aero.inflow import make_dynamic_inflow
    from ..aero.stall import OyeDynamicStall, SteadyStall

    # The quasi-steady lag dW/dt = (W_qs(W) − W)/τ is stable under RK4 for dt < 2.78 τ/(1 − J),
    # J = ∂W_qs/∂W < 0: HAWC2's a(C_T) has no 1/(1 − a) in W_qs to offset the loss of load with W,
    # so J is more negative than with the thesis's momentum and τ = 0.01 s diverges at dt = 0.02 s;
    # τ = 1.5 dt keeps it stable (steady results are the same: W = W_qs at rest).
    qs = {"tau": max(0.01, 1.5 * case.dt)} if case.induction != "thesis" and not case.dynamic_inflow else {}
    return UnsteadyBEM(
        inflow=make_dynamic_inflow(case.inflow_model if case.dynamic_inflow else "quasi_steady", **qs),
        stall=OyeDynamicStall() if case.dynamic_stall else SteadyStall(),
        tip_loss=case.tip_loss, glauert=case.glauert, skew=case.skew, induction=case.induction,
    )


def build(turbine: Turbine, case: Case, *, bem: UnsteadyBEM | None = None):
    """The static model and the operation pytree of ``case`` on ``turbine``."""
    dtype = jnp.result_type(turbine.planform.span)
    rotor = turbine.rotor
    if case.tilt is not None:
        rotor = eqx.tree_at(lambda r: r.tilt, rotor, jnp.asarray(case.tilt, dtype))
    if case.cone is not None:
        rotor = eqx.tree_at(lambda r: r.cone, rotor, jnp.asarray(case.cone, dtype))
    turbine = eqx.tree_at(lambda t: t.rotor, turbine, rotor)
    sp = with_lookup_tables(section_polars(turbine.polars, turbine.planform.rel_thickness))
    kw = {}
    if case.flexible:
        from .structure import flexible_kinematics

        omega0 = case.rotor_speed[1][0] if isinstance(case.rotor_speed, tuple) else case.rotor_speed
        kw["kinematics"], _note = flexible_kinematics(turbine, case.dt, omega=omega0,
                                                      damping_ratio=case.damping_ratio,
                                                      max_omega_dt=1.0 if case.lock_stiff_dofs else math.inf)
        kw["unroll_stages"] = False
    if case.with_torsion:
        from .torsion import QuasiStaticTorsion

        kw["torsion"] = QuasiStaticTorsion.from_turbine(turbine)
    model = SimModel(turbine=turbine, polars=sp, bem=bem if bem is not None else bem_options(case),
                     dt=case.dt, integrator=case.scheme(), **kw)
    speed = jnp.asarray(case.wind_speed, dtype)
    yaw = jnp.asarray(case.wind_yaw, dtype)
    # Always the power-law family (exponent 0 is the uniform wind): one pytree structure for every
    # steady case, so that cases share one compiled step.
    if case.wind_series is None:
        wind = PowerLawShear(speed=speed, ref_height=jnp.asarray(rotor.hub_height, dtype),
                             exponent=jnp.asarray(case.shear_exponent, dtype), yaw=yaw)
    else:
        times, speeds, hold = case.wind_series
        series = Schedule(time=jnp.asarray(times, dtype), value=jnp.asarray(speeds, dtype), hold=bool(hold))
        wind = ScheduledShear(speed=series, ref_height=jnp.asarray(rotor.hub_height, dtype),
                              exponent=jnp.asarray(case.shear_exponent, dtype), yaw=yaw)
    wind = with_tower_shadow(wind, turbine, case.tower_shadow)
    op = Operation(wind=wind, rotor_speed=_schedule(case.rotor_speed, dtype), pitch=_schedule(case.pitch, dtype),
                   control=controller_of(turbine, case))
    return model, op


def with_tower_shadow(wind: AbstractWind, turbine: Turbine, kind: str = "potential") -> AbstractWind:
    """``wind`` as ``kind`` asks: ``"none"`` returns it unchanged (the very same object, so the
    program is bit-identical to one without the option), ``"potential"`` wraps it in a
    :class:`~harpy_jax.wind.TowerShadow` with the turbine's tower table (an
    :class:`~harpy_jax.InputError` when the turbine has none)."""
    from .._errors import InputError
    from ..wind import TowerShadow

    if kind == "none":
        return wind
    if kind != "potential":
        raise InputError("case", "wind.tower_shadow", "'none' or 'potential'", kind)
    if turbine.tower is None:
        raise InputError(f"turbine {turbine.name}", "tables.tower",
                         "a tower table (height [m], radius [m]) in the turbine folder for the tower shadow",
                         "no tower table")
    return TowerShadow(wind=wind, height=turbine.tower.height, radius=turbine.tower.radius)


def controller_of(turbine: Turbine, case: Case):
    """The :class:`~harpy_jax.control.FreeRotor` that ``case.control`` names, or None.

    ``"dtu_10mw"``: :meth:`VariableSpeedPitchController.from_turbine` with λ_opt = 7.5 and
    C_P,opt = 0.4679 (WT_general_properties.xlsx) and the turbine's controller data (KP, KI, KK,
    limits), the torque PI at 0.05 Hz, ζ 0.7; the ``[control]`` options override them. With
    ``pitch_frequency_hz`` or ``pitch_damping`` the pitch gains and the gain schedule are tuned
    instead (:meth:`VariableSpeedPitchController.tuned_for`, appendix D) from the steady BEM's
    torque (:func:`harpy_jax.control.tuning.steady_torque`, ``jax.grad`` of it over pitch with the
    wake frozen), with the momentum relation of the case's induction
    (:func:`harpy_jax.aero.unsteady_bem.steady_a_ct`: ``"thesis"`` → ``"glauert"``, ``"hawc2"`` →
    ``"hawc2"``), as experiments 003 and 004 tune it.
    """
    from ..control import FreeRotor, VariableSpeedPitchController

    if case.control == "none":
        return None
    opts = dict(case.control_options)
    common = {}
    if "constant_power" in opts:
        common["constant_power"] = opts["constant_power"]
    if "filter_frequency_hz" in opts:
        common["filter_frequency"] = opts["filter_frequency_hz"]
    for key in ("pitch_kp", "pitch_ki"):
        if key in opts:
            common[key] = opts[key]
    torque_kw = dict(torque_frequency=opts.get("torque_frequency_hz", 0.05), torque_damping=opts.get("torque_damping", 0.7))
    if "pitch_frequency_hz" in opts or "pitch_damping" in opts:
        from ..aero.unsteady_bem import steady_a_ct
        from ..control.tuning import steady_torque

        torque = steady_torque(turbine, a_ct=steady_a_ct(case.induction))
        ctrl = VariableSpeedPitchController.tuned_for(
            turbine, torque, pitch_frequency=opts.get("pitch_frequency_hz", 0.06),
            pitch_damping=opts.get("pitch_damping", 0.7), dt=case.dt, **torque_kw, **common,
        )
    else:
        ctrl = VariableSpeedPitchController.from_turbine(
            turbine, tsr_opt=opts.get("tsr_opt", 7.5), cp_opt=opts.get("cp_opt", 0.4679), **torque_kw, **common,
        )
    return FreeRotor.from_turbine(turbine, ctrl)


def run(model: SimModel, state: SimState, op: Operation, n_steps: int, snap_steps=None):
    """``n_steps`` steps (RK4 or Newmark, ``model.integrator``) from ``state``. Pure; ``n_steps`` is static.

    Args:
        snap_steps: int array (n_snap,) of step indices (relative to this call) at which the
            spanwise channels are kept; None keeps none.

    Returns:
        (final state, outputs dict of (n_steps, ...) arrays, snapshots dict of (n_snap, blade, sec)).
    """
    snap_steps = jnp.zeros((0,), jnp.int32) if snap_steps is None else jnp.asarray(snap_steps, jnp.int32)
    _, (_, span0) = jax.eval_shape(lambda s: step(model, s, op), state)
    buf0 = {k: jnp.zeros(snap_steps.shape + v.shape, v.dtype) for k, v in span0.items()}

    def body(carry, i):
        s, buf = carry
        s_new, (out, span) = step(model, s, op)
        hit = snap_steps == i  # (n_snap,)
        buf = {k: jnp.where(hit.reshape(hit.shape + (1,) * span[k].ndim), span[k][None], buf[k]) for k in buf}
        return (s_new, buf), out

    (state, buf), outs = jax.lax.scan(body, (state, buf0), jnp.arange(n_steps, dtype=jnp.int32))
    return state, outs, buf


def host_devices(n: int) -> None:
    """Make the CPU backend expose ``n`` host devices (JAX's ``jax_num_cpu_devices``, the same as
    ``XLA_FLAGS=--xla_force_host_platform_device_count=n``), so that :func:`batch_runner` can
    split a batch over the cores. Call before JAX's backend is first used (before any array is
    made); raises RuntimeError if it was already started with fewer devices."""
    if n < 1:
        raise ValueError(f"host_devices: n must be >= 1, got {n}")
    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except RuntimeError as err:
        if len(jax.devices("cpu")) < n:
            raise RuntimeError(
                f"host_devices({n}): JAX's CPU backend is already started with {len(jax.devices('cpu'))} "
                "device(s); call host_devices (or set XLA_FLAGS=--xla_force_host_platform_device_count="
                f"{n}) before the first JAX computation") from err


from .._xla import YNN_OFF_FLAG, no_ynn_fusions  # noqa: E402,F401  (re-exported)


def batch_runner(fn, devices: int | None = None):
    """``call(shared, *batch)``: ``fn(shared, *case)`` ``vmap``-ed over the leading axis of every
    leaf of ``batch`` (one case a row), jit-compiled; ``shared`` (e.g. the :class:`SimModel`) is
    the same for every case.

    ``devices``: None or 1 runs the batch on one device, as one vmapped computation. N > 1
    splits the batch over the first N devices (``jax.shard_map`` over a one-axis mesh, the shared
    arguments replicated; no communication between the parts): on a CPU those are host devices
    (:func:`host_devices`), one part per core, since XLA runs one small-kernel computation on one
    core. A batch whose size is not a multiple of N is padded with copies of its last case, which
    are cut from the results. The results are those of the unsplit vmapped run.
    ``call.compile(shared, *batch)`` compiles without running (for timing the compile) and
    returns the compiled ``call`` for arguments of those shapes.
    """
    n_dev = 1 if devices is None else int(devices)
    if n_dev < 1:
        raise ValueError(f"batch_runner: devices must be None or >= 1, got {devices}")
    mesh = None
    if n_dev > 1:
        devs = jax.devices()
        if len(devs) < n_dev:
            raise ValueError(
                f"batch_runner: {n_dev} devices asked for, {len(devs)} available ({devs[0].platform}); on a "
                f"CPU call harpy_jax.sim.simulate.host_devices({n_dev}) before the first JAX computation")
        mesh = jax.sharding.Mesh(np.asarray(devs[:n_dev]), ("batch",))

    @eqx.filter_jit
    def apply(shared, batch):
        dyn, static = eqx.partition(shared, eqx.is_array)

        def local(dyn, batch):
            sh = eqx.combine(dyn, static)
            return jax.vmap(lambda case: fn(sh, *case))(batch)

        if mesh is None:
            return local(dyn, batch)
        P = jax.sharding.PartitionSpec
        # check_vma off: the per-device body has no collectives, and the simulator's scans start
        # from unbatched carries (zero buffers) that the varying-axis check would reject.
        return jax.shard_map(local, mesh=mesh, in_specs=(P(), P("batch")), out_specs=P("batch"),
                             check_vma=False)(dyn, batch)

    def _pad(batch):
        sizes = {x.shape[0] for x in jax.tree_util.tree_leaves(batch)}
        if len(sizes) != 1:
            raise ValueError(f"batch_runner: the batch's leaves have different leading sizes {sorted(sizes)}")
        (n,) = sizes
        pad = (-n) % n_dev
        if pad:
            batch = jax.tree_util.tree_map(
                lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), batch)
        return n, pad, batch

    def call(shared, *batch):
        n, pad, batch = _pad(batch)
        out = apply(shared, batch)
        return jax.tree_util.tree_map(lambda x: x[:n], out) if pad else out

    def compile_(shared, *batch):
        compiled = apply.lower(shared, _pad(batch)[2]).compile()

        def run_compiled(shared, *batch):
            n, pad, batch = _pad(batch)
            out = compiled(shared, batch)
            return jax.tree_util.tree_map(lambda x: x[:n], out) if pad else out

        return run_compiled

    call.compile = compile_
    return call


@eqx.filter_jit
def _initial(model, op):
    return initial_state(model, op)


@eqx.filter_jit
def _chunk(model, state, op, n_steps, snap_steps):
    return run(model, state, op, n_steps, snap_steps)


@dataclass
class SimResult:
    """The channels of a run (NumPy), with units and descriptions.

    Attributes:
        case: the case that was run.
        time: (n,) [s].
        channels: name -> (n, ...) array (see :data:`CHANNELS`).
        spanwise_time: (n_snap,) [s] of the spanwise snapshots.
        spanwise: name -> (n_snap, blade, sec) (see :data:`SPANWISE`).
        span: section positions along the blade [m] (sec,).
        complete: False when the run stopped early (non-finite outputs or an error).
        message: why it stopped early.
        compile_s, wall_s: timings [s].
    """

    case: Case
    time: np.ndarray
    channels: dict
    spanwise_time: np.ndarray
    spanwise: dict
    span: np.ndarray
    complete: bool = True
    message: str = ""
    compile_s: float = 0.0
    wall_s: float = 0.0
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.channels[name]

    def to_xarray(self):
        """An :class:`xarray.Dataset` with units and descriptions as attributes."""
        import xarray as xr

        data = {}
        for name, arr in self.channels.items():
            unit, dims, desc = CHANNELS[name]
            data[name] = (("time",) + dims, arr, {"units": unit, "description": desc})
        for name, arr in self.spanwise.items() if len(self.spanwise_time) else ():
            unit, desc = SPANWISE[name]
            data[f"span_{name}"] = (("snapshot", "blade", "section"), arr, {"units": unit, "description": desc})
        coords = {
            "time": ("time", self.time, {"units": "s"}),
            "snapshot_time": ("snapshot", self.spanwise_time, {"units": "s"}),
            "span": ("section", self.span, {"units": "m", "description": "distance from the blade root"}),
        }
        attrs = {"case": self.case.name, "complete": int(self.complete), "message": self.message}
        attrs.update({k: v for k, v in self.meta.items() if isinstance(v, (int, float, str))})
        return xr.Dataset(data, coords=coords, attrs=attrs)


def settled_mean(time, values, omega, n_rev: int = 1):
    """Mean of ``values`` over the last ``n_rev`` whole revolutions (constant Ω assumed)."""
    dt = float(time[1] - time[0]) if len(time) > 1 else 1.0
    period = 2.0 * math.pi / float(omega)
    n = int(round(n_rev * period / dt))
    n = max(1, min(n, len(time)))
    return np.mean(values[-n:], axis=0)


def iter_simulate(turbine: Turbine, case: Case, *, chunk_steps: int = 2500, progress: bool | None = None,
                  bem: UnsteadyBEM | None = None) -> Iterator[dict]:
    """Run ``case`` chunk by chunk, yielding dicts with the chunk's NumPy outputs.

    The first item is ``{"kind": "start", "compile_s", "model", "op"}``; then one
    ``{"kind": "chunk", "outputs", "snapshots", "snap_steps", "wall_s"}`` per chunk. Stops (after
    yielding the chunk) at the first non-finite channel value, with ``"nonfinite": True``.
    """
    import time as _time

    model, op = build(turbine, case, bem=bem)
    n = case.n_steps
    chunk = min(chunk_steps, n)
    n_chunks = -(-n // chunk)
    snap_all = np.array(sorted({min(n - 1, int(round(t / case.dt))) for t in case.spanwise_times}), dtype=np.int64)
    t0 = _time.perf_counter()
    state = _initial(model, op)
    # Compile the chunk once (same shapes every call: the last chunk is padded and cut).
    dummy = jnp.full((max(1, len(snap_all)),), -1, jnp.int32)
    compiled_state, _, _ = _chunk(model, state, op, chunk, dummy)
    jax.block_until_ready(compiled_state)
    compile_s = _time.perf_counter() - t0
    yield {"kind": "start", "compile_s": compile_s, "model": model, "op": op}
    bar = None
    if progress is None:
        progress = n_chunks > 2
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n * case.dt, unit="s", desc=f"{case.name}", leave=False)
    try:
        for c in range(n_chunks):
            start = c * chunk
            rel = snap_all - start
            rel_pad = np.full((max(1, len(snap_all)),), -1, np.int64)
            rel_pad[: len(rel)] = np.where((rel >= 0) & (rel < chunk), rel, -1)
            tc = _time.perf_counter()
            state, outs, buf = _chunk(model, state, op, chunk, jnp.asarray(rel_pad, jnp.int32))
            outs = jax.tree_util.tree_map(np.asarray, outs)
            buf = jax.tree_util.tree_map(np.asarray, buf)
            wall = _time.perf_counter() - tc
            keep = min(chunk, n - start)
            outs = {k: v[:keep] for k, v in outs.items()}
            hit = [(j, int(rel_pad[j])) for j in range(len(snap_all)) if 0 <= rel_pad[j] < keep]
            nonfinite = not all(np.all(np.isfinite(v)) for v in outs.values())
            if bar is not None:
                bar.update(keep * case.dt)
            yield {"kind": "chunk", "outputs": outs, "snapshots": {k: v for k, v in buf.items()},
                   "snap_hits": hit, "snap_steps": snap_all, "wall_s": wall, "nonfinite": nonfinite}
            if nonfinite:
                return
    finally:
        if bar is not None:
            bar.close()


class Collector:
    """Accumulates :func:`iter_simulate` items into a :class:`SimResult` (partial results too)."""

    def __init__(self, case: Case, span):
        self.case = case
        self.span = np.asarray(span)
        self.outputs: list[dict] = []
        self.snap = {}
        self.snap_time = {}
        self.compile_s = 0.0
        self.wall_s = 0.0
        self.complete = False
        self.message = ""

    def add(self, item: dict):
        if item["kind"] == "start":
            self.compile_s = item["compile_s"]
            return
        self.outputs.append(item["outputs"])
        self.wall_s += item["wall_s"]
        for j, _ in item["snap_hits"]:
            self.snap[j] = {k: v[j] for k, v in item["snapshots"].items()}
            self.snap_time[j] = float(item["snap_steps"][j]) * self.case.dt
        if item["nonfinite"]:
            self.message = "stopped: non-finite values in the outputs"

    def result(self, complete: bool, message: str = "") -> SimResult:
        if self.outputs:
            outs = {k: np.concatenate([o[k] for o in self.outputs]) for k in self.outputs[0]}
        else:
            outs = {k: np.zeros((0,) + (0,) * len(dims)) for k, (_, dims, _) in CHANNELS.items()}
            outs["time"] = np.zeros((0,))
        time = outs.pop("time")
        keys = sorted(self.snap)
        if keys:
            spanwise = {k: np.stack([self.snap[j][k] for j in keys]) for k in self.snap[keys[0]]}
        else:
            spanwise = {k: np.zeros((0, 0, self.span.shape[0])) for k in SPANWISE}
        channels = {k: outs[k] for k in CHANNELS if k in outs}
        return SimResult(
            case=self.case, time=time, channels=channels,
            spanwise_time=np.array([self.snap_time[j] for j in keys]), spanwise=spanwise,
            span=self.span, complete=complete and not self.message, message=message or self.message,
            compile_s=self.compile_s, wall_s=self.wall_s,
        )


def simulate(turbine: Turbine | str, case: Case | str | None = None, *, progress: bool | None = None,
             chunk_steps: int = 2500, bem: UnsteadyBEM | None = None) -> SimResult:
    """Simulate ``case`` on ``turbine`` and return the named channels.

    Args:
        turbine: a :class:`Turbine` or a name/path for :func:`harpy_jax.load_turbine`.
        case: a :class:`Case`, a thesis case name ("1.0" ... "1.4") or None (thesis case 1.4).
        progress: show a tqdm bar (default: for runs of more than two chunks).
        chunk_steps: steps per compiled scan chunk.
        bem: override the unsteady-BEM options the case implies.
    """
    from .case import thesis_case

    if isinstance(turbine, str):
        from .. import load_turbine

        turbine = load_turbine(turbine)
    if case is None:
        case = thesis_case("1.4")
    elif isinstance(case, str):
        case = thesis_case(case)
    col = Collector(case, turbine.planform.span)
    for item in iter_simulate(turbine, case, chunk_steps=chunk_steps, progress=progress, bem=bem):
        col.add(item)
    res = col.result(complete=True)
    if not res.complete:
        raise FloatingPointError(f"{case.name}: {res.message} (at t ≈ {res.time[-1] if len(res.time) else 0:.2f} s)")
    return res


def with_sections(turbine: Turbine, n_sections: int) -> Turbine:
    """The turbine with its planform resampled to ``n_sections`` sections (cosine spacing, so
    both the root and the tip stay in and the tip is resolved). For small tests and studies of the
    spanwise resolution; the polars are re-interpolated to the new relative thickness by
    :func:`build`."""
    pf = turbine.planform
    span = np.asarray(pf.span)
    s = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n_sections)))
    new_span = span[0] + (span[-1] - span[0]) * s
    dtype = jnp.result_type(pf.span)

    def f(x):
        return jnp.asarray(np.interp(new_span, span, np.asarray(x)), dtype)

    new = type(pf)(span=jnp.asarray(new_span, dtype), chord=f(pf.chord), twist=f(pf.twist),
                   rel_thickness=f(pf.rel_thickness), pitch_axis=f(pf.pitch_axis),
                   prebend=f(pf.prebend), sweep=f(pf.sweep))
    return eqx.tree_at(lambda t: t.planform, turbine, new)
