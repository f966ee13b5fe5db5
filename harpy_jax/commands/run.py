"""``harpy run [CASE.toml] [--out DIR] [--tower-shadow none|potential]``: simulate a load case,
write NetCDF + summary.json.

Without a case file it runs the built-in default, the thesis's load case 2.0 (table 51: DTU 10 MW,
8 m/s, Ω = 0.673 rad/s, pitch 0, tilt 5°, cone 2.5°, power-law shear 0.2, flexible structure,
dynamic inflow and stall) for 100 s, and prints a short summary. Whatever was computed before a
failure is written before the error propagates.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case", nargs="?", default=None,
                        help="a TOML case file (default: the thesis's load case 2.0, 100 s)")
    parser.add_argument("--out", default=None, help="folder for result.nc and summary.json "
                        "(default: none for the built-in case, else the case file's name without .toml)")
    parser.add_argument("--duration", type=float, default=None, help="override the simulated time [s]")
    parser.add_argument("--rigid", action="store_true", help="switch the flexible structure off")
    parser.add_argument("--integrator", choices=("rk4", "newmark"), default=None,
                        help="override the case's time integrator (newmark: implicit Newmark-beta, for stiff structures)")
    parser.add_argument("--all-dofs", action="store_true",
                        help="keep the DOFs too stiff for an explicit step active (lock_stiff_dofs = false; with --integrator newmark)")
    parser.add_argument("--torsion", action=argparse.BooleanOptionalAction, default=None,
                        help="quasi-static blade torsion on/off (default: the case's; on when flexible)")
    parser.add_argument("--tower-shadow", choices=("none", "potential"), default=None,
                        help="override the case's [wind] tower_shadow (potential: the tower's potential flow)")
    parser.add_argument("--induction", choices=("thesis", "hawc2", "hawc2_yaw"), default=None,
                        help="quasi-steady induction: the thesis's yawed momentum + Glauert, or HAWC2's a(C_T) "
                             "polynomial (hawc2_yaw: with Madsen's reduction in yaw); default: the case's")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def summary_of(res) -> dict:
    """Means over the last whole revolution (blade 1 for per-blade channels)."""
    import numpy as np

    from ..sim.simulate import settled_mean

    ch = res.channels
    out = {"case": res.case.name, "complete": res.complete, "message": res.message,
           "simulated_s": float(res.time[-1] + res.case.dt) if len(res.time) else 0.0,
           "compile_s": res.compile_s, "wall_s": res.wall_s}
    if len(res.time) < 2:
        return out
    omega = float(np.mean(ch["rotor_speed"]))
    m = lambda k: float(np.atleast_1d(settled_mean(res.time, ch[k], omega))[0])  # noqa: E731
    out["last_revolution_mean"] = {
        "cp": m("cp"), "ct": m("ct"), "aero_power_W": m("aero_power"), "thrust_N": m("thrust"),
        "shaft_torque_Nm": m("shaft_torque"), "root_Mx_Nm": m("root_mx"), "root_My_Nm": m("root_my"),
        "root_Mx_aero_Nm": m("root_mx_aero"), "root_My_aero_Nm": m("root_my_aero"),
        "tip_flap_m": m("tip_flap"), "tip_edge_m": m("tip_edge"), "tower_top_y_m": m("tower_top_y"),
        "rotor_speed_rpm": m("rotor_speed") * 30.0 / np.pi, "pitch_deg": float(np.degrees(m("pitch"))),
    }
    if "tip_twist" in ch:  # blade torsion
        out["last_revolution_mean"]["tip_twist_deg"] = float(np.degrees(m("tip_twist")))
    if "electrical_power" in ch:  # free rotor
        out["last_revolution_mean"].update(electrical_power_W=m("electrical_power"),
                                           generator_torque_Nm=m("generator_torque"))
    return out


def default_case():
    """The built-in main job: the thesis's load case 2.0 (table 51), 100 s, flexible."""
    from ..sim.case import thesis_case

    return thesis_case("2.0", duration=100.0, name="thesis 2.0 (built-in default)")


def run(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)  # the simulator's reference precision
    from ..io.turbine_format import load_turbine
    from ..sim.case import read_case
    from ..sim.simulate import Collector, iter_simulate

    if args.case is None:
        case = default_case()
        out_dir = Path(args.out) if args.out else None
    else:
        case = read_case(args.case)
        out_dir = Path(args.out) if args.out else Path(args.case).with_suffix("")
    if args.duration is not None:
        case = case.replace(duration=args.duration)
    if args.rigid:
        case = case.replace(flexible=False)
    if args.integrator is not None:
        case = case.replace(integrator=args.integrator)
    if args.all_dofs:
        case = case.replace(lock_stiff_dofs=False)
    if getattr(args, "torsion", None) is not None:
        case = case.replace(torsion=args.torsion)
    if args.tower_shadow is not None:
        case = case.replace(tower_shadow=args.tower_shadow)
    if getattr(args, "induction", None) is not None:
        case = case.replace(induction=args.induction)
    turbine = load_turbine(case.turbine)
    col = Collector(case, turbine.planform.span)
    error = None
    try:
        for item in iter_simulate(turbine, case, progress=False if args.no_progress else None):
            col.add(item)
    except BaseException as err:  # write what was computed, then re-raise
        error = err
    res = col.result(complete=error is None, message=f"{type(error).__name__}: {error}" if error else "")
    summ = summary_of(res)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        res.to_xarray().to_netcdf(out_dir / "result.nc", engine="h5netcdf")
        (out_dir / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
    if error is not None:
        raise error
    s = summ.get("last_revolution_mean", {})
    print(f"{case.name}: {summ['simulated_s']:.1f} s simulated in {res.wall_s:.1f} s "
          f"(+ {res.compile_s:.1f} s compile)")
    if s:
        print(f"  last revolution: CP {s['cp']:.4f}  CT {s['ct']:.4f}  power {s['aero_power_W'] / 1e6:.3f} MW  "
              f"thrust {s['thrust_N'] / 1e3:.1f} kN  torque {s['shaft_torque_Nm'] / 1e6:.3f} MN m")
        print(f"  blade 1 root Mx {s['root_Mx_Nm'] / 1e6:.2f} MN m  My {s['root_My_Nm'] / 1e6:.2f} MN m  "
              f"tip flap {s['tip_flap_m']:.2f} m  edge {s['tip_edge_m']:.2f} m")
        if "electrical_power_W" in s:
            print(f"  closed loop: electrical power {s['electrical_power_W'] / 1e6:.3f} MW  rotor speed "
                  f"{s['rotor_speed_rpm']:.3f} rpm  pitch {s['pitch_deg']:.2f} deg  generator torque "
                  f"{s['generator_torque_Nm'] / 1e3:.1f} kN m")
    if not res.complete:
        print(f"  incomplete: {res.message}")
        return 1
    if out_dir is not None:
        print(f"  wrote {out_dir / 'result.nc'} and {out_dir / 'summary.json'}")
    return 0
