"""The HAWC2 -> harpy-jax converter against the committed turbines/dtu_10mw and the thesis's data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.cli import main
from harpy_jax.io import hawc2
from harpy_jax.io.convert import C2Spline, ThesisData, hawc2_to_folder, planform_from_c2, thesis_data_from_xlsx

COMMITTED = Path(hj.__file__).parent / "turbines" / "dtu_10mw"


def _htc(shared: Path) -> Path:
    return shared / "DTU_10MW_RWT" / "hawc2_model" / "htc" / "DTU_10MW_RWT_v9_stepwind.htc"


def _same_tree(a: Path, b: Path) -> None:
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert fa == fb
    for rel in fa:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), f"{rel} differs from the committed file"


def test_converter_reproduces_the_committed_folder(shared, tmp_path):
    out = tmp_path / "dtu_10mw"
    assert main(["convert", "hawc2", str(_htc(shared)), str(out)]) == 0
    _same_tree(COMMITTED, out)


def test_converter_with_the_xlsx_gives_the_same_folder(shared, tmp_path):
    xlsx = shared / "DTU_10MW_RWT" / "harpy_turbine_data" / "WT_general_properties.xlsx"
    assert thesis_data_from_xlsx(xlsx) == ThesisData()  # the defaults are the xlsx's values
    out = hawc2_to_folder(_htc(shared), tmp_path / "x", xlsx=xlsx)
    _same_tree(COMMITTED, out)


def test_v5_htc_names_files_that_do_not_exist(shared, tmp_path):
    # The v5 htc writes lower-case data file names; on a case-sensitive file system they are absent.
    with pytest.raises(hj.InputError) as e:
        hawc2_to_folder(shared / "DTU_10MW_RWT" / "hawc2_model" / "htc" / "DTU_10MW_RWT_v5_stepwind.htc", tmp_path / "v5")
    assert e.value.field == "aero.ae_filename" and "case-sensitive" in e.value.expected


def test_springs_against_the_thesis(shared):
    t = hj.load_turbine("dtu_10mw")
    # Thesis eq. 2.49 "G_t,z = 4.22E+09"; WT_general_properties.xlsx 'Overall', "Tower torsional
    # equivalent stiffness" = 4222467465.86882 N m/rad (the same integral over the tower st set 1).
    assert float(t.nacelle.g_tz) == pytest.approx(4222467465.86882, rel=1e-10)
    # Thesis eq. 2.48 "G_s,y = G I_p / s_l = 2.317E+9"; xlsx 'Drive Train': G = 8.08e10, I_p = 0.2036,
    # s_l = 7.1 m.
    assert float(t.nacelle.g_sy) == pytest.approx(8.08e10 * 0.2036 / 7.1, rel=1e-10)
    assert float(t.nacelle.g_sy) == pytest.approx(2.317e9, rel=5e-4)
    # xlsx 'Overall' "Tower linear equivalent stiffness" 1705652.82394341 N/m (eq. 2.52 misprints it).
    assert float(t.nacelle.k_tx) == pytest.approx(1705652.82394341, rel=1e-11)
    assert float(t.nacelle.k_ty) == float(t.nacelle.k_tx)


def test_masses_and_rotor_against_the_xlsx(shared):
    t = hj.load_turbine("dtu_10mw")
    # WT_general_properties.xlsx 'Overall': nacelle 446036 kg, hub 105520 kg, hub inertia
    # 325670.96 kg m², tilt inertia 4.106e6, hub diameter 5.6 m, rotor diameter 178.332 m, hub
    # overhang 7.1 m (along the shaft), shaft tilt 5 deg, precone −2.5 deg (our cone +2.5, tips upwind).
    assert float(t.nacelle.nacelle_mass) == pytest.approx(446036, rel=1e-4)  # htc: 4.4604e5
    assert float(t.nacelle.hub_mass) == 105520.0
    assert float(t.nacelle.hub_inertia) == pytest.approx(325670.96, rel=1e-4)  # htc: 3.257e5
    assert float(t.nacelle.nacelle_inertia_tilt) == 4.106e6
    # The htc's towertop concentrated mass Ixx, Iyy, Izz = 4.106e6, 4.106e5, 4.106e6 in HAWC2's
    # frame (x lateral, y downwind, z down): tilt, roll, yaw. The xlsx labels the 410600 "Lateral
    # Axis"; by the htc it is the roll (fore-aft) axis.
    assert float(t.nacelle.nacelle_inertia_yaw) == 4.106e6 and float(t.nacelle.nacelle_inertia_roll) == 4.106e5
    assert float(t.rotor.hub_radius) == pytest.approx(5.6 / 2, rel=1e-12)
    assert float(t.rotor.tip_radius) == pytest.approx(178.332 / 2, abs=1e-3)
    assert float(t.rotor.shaft_length) == pytest.approx(7.1, rel=1e-12)
    np.testing.assert_allclose(np.degrees([float(t.rotor.tilt), float(t.rotor.cone)]), [5.0, 2.5], rtol=1e-12)
    assert float(t.drivetrain.efficiency) == 0.94  # xlsx 'Drive Train' 94 %
    # Generator inertia × ratio² = the htc's 3.751e6 kg m² on the low-speed shaft.
    lss = float(t.drivetrain.generator_inertia) * float(t.drivetrain.gearbox_ratio) ** 2
    assert lss == pytest.approx(3.751e6, rel=1e-4)
    # xlsx 'Overall' minimum / maximum rotor speed 6 / 9.6 rpm; htc controller 0.628 / 1.005 rad/s.
    assert float(t.controller.min_rotor_speed) == pytest.approx(6 * np.pi / 30, rel=1e-3)
    assert float(t.controller.rated_rotor_speed) == pytest.approx(9.6 * np.pi / 30, rel=1e-3)
    assert float(t.controller.rated_power) == 10e6


def test_planform_against_the_thesis_table(shared):
    """Our c2_def interpretation reproduces the thesis's planform table (Blade_planform_properties_coarse).

    The thesis table (z from the rotor centre, twist in HAWC2's sign, y = pre-bend, x = 0, pitch
    axis as chord fraction) is compared at its own 40 stations with the c2_def spline the converter
    uses. Measured: twist ≤ 0.083 deg, pre-bend ≤ 1.7 mm, pitch axis ≤ 0.0097 of chord (with the
    table's chord; the ae file's chord differs near the tip, ≤ 0.234 m at the last station).
    """
    path = _htc(shared)
    bodies = hawc2.main_bodies(hawc2.read_htc(path), path)
    table = np.loadtxt(shared / "DTU_10MW_RWT" / "harpy_turbine_data" / "Blade_planform_properties_coarse.txt")
    table = table[1:]  # the first row is the rotor centre (z = 0), inside the hub
    span = table[:, 2] - 2.8
    x, y, tw = C2Spline(bodies["blade1"].c2_def).at_z(span)
    pitch_axis, prebend, sweep, twist = planform_from_c2(table[:, 4], x, y, tw)
    assert np.max(np.abs(-twist - table[:, 3])) < 0.1  # deg; the table's twist has HAWC2's sign
    assert np.max(np.abs(prebend - table[:, 1])) < 2e-3  # m
    assert np.max(np.abs(pitch_axis - table[:, 5])) < 0.01
    assert np.all(sweep == 0) and np.all(table[:, 0] == 0)
    # The committed planform (at the 40 ae sections) against the table interpolated there.
    # Measured: twist ≤ 0.053 deg, pre-bend ≤ 1.5 mm; chord (copied from the ae file) ≤ 0.016 m but
    # at the last two sections (0.034 m and 0.234 m: the ae file's tip chord 0.834 m, the table's 0.6 m).
    t = hj.load_turbine("dtu_10mw")
    s = np.asarray(t.planform.span)
    assert s[0] >= span[0] and abs(s[-1] - span[-1]) < 1e-9
    np.testing.assert_allclose(np.degrees(np.asarray(t.planform.twist)), -np.interp(s, span, table[:, 3]), atol=0.06)
    np.testing.assert_allclose(np.asarray(t.planform.prebend), np.interp(s, span, table[:, 1]), atol=2e-3)
    d_chord = np.abs(np.asarray(t.planform.chord) - np.interp(s, span, table[:, 4]))
    assert d_chord[:-2].max() < 0.016 and d_chord[-2] < 0.035 and d_chord[-1] < 0.24
