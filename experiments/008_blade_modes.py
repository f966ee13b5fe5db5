"""Experiment 008: the DTU 10 MW blade modes from our beam finite-element model (issue 2, items 5-6).

Measures the acceptance figures of the differentiable blade modal solver
(``harpy_jax.structure.modes.blade_modes`` on ``load_turbine("dtu_10mw")``):

- standstill frequencies against HAWCStab2 (``harpy_turbine_data/freq.cmb``, speed-0 row), target
  within 2 %;
- modal assurance criterion (MAC) against the thesis's ``mode_shapes.dat`` (HAWCStab2 shapes,
  (φ_x, φ_y) stacked), target ≥ 0.98 for the first three modes;
- blade mass against the DTU 10 MW report's 41,716 kg, target within 0.5 %;
- ``jax.grad`` of the 1st-flap frequency with respect to a bending-stiffness scale factor (EI_flap
  and EI_edge scaled together) against a central finite difference, target 1e-6 relative;
- for information: the centrifugally stiffened frequencies at the rated rotor speed.

Usage: ``python experiments/008_blade_modes.py [--json FILE] [--shared DIR]``. ``--shared`` is the
reference folder (default ``$HARPY_SHARED`` or ``../shared/reference`` beside the checkout).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import harpy_jax as hj  # noqa: E402
from harpy_jax.structure.modes import blade_mass, blade_modes  # noqa: E402

# HAWCStab2 standstill blade frequencies [Hz], harpy_turbine_data/freq.cmb, speed-0 row, modes 1-5.
HAWCSTAB2_HZ = {"1st flap": 0.610455, "1st edge": 0.930874, "2nd flap": 1.73924, "2nd edge": 2.76083,
                "3rd flap": 3.57455}
DTU_REPORT_BLADE_MASS = 41_716.0  # [kg], Bak et al. (2013), DTU 10 MW RWT report


def mac(a: np.ndarray, b: np.ndarray) -> float:
    return float((a @ b) ** 2 / ((a @ a) * (b @ b)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="write the measured figures to FILE")
    ap.add_argument("--shared", default=None, help="reference data folder (…/shared/reference)")
    args = ap.parse_args(argv)
    shared = Path(args.shared or os.environ.get("HARPY_SHARED", REPO.parent / "shared") )
    if (shared / "reference").is_dir():
        shared = shared / "reference"
    data = shared / "DTU_10MW_RWT" / "harpy_turbine_data"

    turbine = hj.load_turbine("dtu_10mw")
    t0 = time.perf_counter()
    modes = blade_modes(turbine, 5)
    jax.block_until_ready(modes.frequency_hz)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(blade_modes(turbine, 5).frequency_hz)
    t_second = time.perf_counter() - t0

    ref = dict(HAWCSTAB2_HZ)
    cmb = data / "freq.cmb"
    if cmb.is_file():
        row = np.atleast_2d(np.loadtxt(cmb))[0]
        assert row[0] == 0.0
        ref = dict(zip(HAWCSTAB2_HZ, row[1:6]))
    freq = []
    for name, f in zip(modes.names, np.asarray(modes.frequency_hz)):
        r = ref.get(name)
        freq.append({"name": name, "frequency_hz": float(f), "hawcstab2_hz": r,
                     "error_pct": None if r is None else 100.0 * (float(f) / r - 1.0)})

    macs = None
    shapes = data / "mode_shapes.dat"
    if shapes.is_file():
        table = np.loadtxt(shapes)
        z = table[:, 0] - float(turbine.rotor.hub_radius)  # radius from the rotor centre → from the root
        span = np.asarray(modes.span)
        macs = []
        for k in range(modes.n_modes):
            hs2 = np.concatenate([table[:, 1 + 3 * k], table[:, 2 + 3 * k]])
            ours = np.concatenate([np.interp(z, span, np.asarray(modes.phi_x[k])),
                                   np.interp(z, span, np.asarray(modes.phi_y[k]))])
            macs.append(mac(hs2, ours))

    mass = float(blade_mass(turbine.structure))

    names3 = modes.names[:3]

    def f_flap(scale):
        s = turbine.structure
        s = eqx.tree_at(lambda b: (b.ei_flap, b.ei_edge), s, (s.ei_flap * scale, s.ei_edge * scale))
        return blade_modes(eqx.tree_at(lambda t: t.structure, turbine, s), 3, names=names3).frequency_hz[0]

    grad = float(jax.grad(f_flap)(1.0))
    h = 1e-4
    fd = float((f_flap(1.0 + h) - f_flap(1.0 - h)) / (2 * h))

    rated = float(turbine.controller.rated_rotor_speed)
    spin = blade_modes(turbine, 5, rated)

    doc = {
        "turbine": turbine.name,
        "solver": "Timoshenko beam FE, flap-edge coupled by the principal-axis angle, flexible torsion, "
                  "one element per structural station interval",
        "standstill": freq,
        "max_abs_frequency_error_pct": max(abs(m["error_pct"]) for m in freq if m["error_pct"] is not None),
        "mac_vs_mode_shapes_dat": macs,
        "blade_mass_kg": mass,
        "blade_mass_reference_kg": DTU_REPORT_BLADE_MASS,
        "blade_mass_error_pct": 100.0 * (mass / DTU_REPORT_BLADE_MASS - 1.0),
        "grad_flap_freq_wrt_ei_scale": {"autodiff": grad, "central_fd": fd, "h": h,
                                        "rel_diff": abs(grad / fd - 1.0)},
        "rated_rotor_speed_rad_s": rated,
        "stiffened_at_rated": [{"name": n, "frequency_hz": float(f)} for n, f in zip(spin.names, spin.frequency_hz)],
        "time_first_call_s": t_first,
        "time_second_call_s": t_second,
        "device": str(jax.devices()[0]),
    }
    print(f"{turbine.name}: blade mass {mass:.1f} kg (DTU report {DTU_REPORT_BLADE_MASS:.0f} kg, "
          f"{doc['blade_mass_error_pct']:+.3f} %)")
    print("mode         ours [Hz]  HAWCStab2   error    MAC")
    for k, m in enumerate(freq):
        mk = "" if macs is None else f"{macs[k]:.5f}"
        print(f"  {m['name']:<10s} {m['frequency_hz']:.5f}   {m['hawcstab2_hz']:.5f}  {m['error_pct']:+.2f} %  {mk}")
    g = doc["grad_flap_freq_wrt_ei_scale"]
    print(f"d f_1flap / d EI-scale: autodiff {grad:.10f}, central FD {fd:.10f}, rel diff {g['rel_diff']:.2e}")
    print(f"at rated {rated:.3f} rad/s: " + ", ".join(f"{m['name']} {m['frequency_hz']:.4f}" for m in doc["stiffened_at_rated"]))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {args.json}")
    ok = (doc["max_abs_frequency_error_pct"] < 2.0 and abs(doc["blade_mass_error_pct"]) < 0.5
          and g["rel_diff"] < 1e-6 and (macs is None or min(macs[:3]) >= 0.98))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
