"""HAWC2 readers (st, ae, pc, htc) on small synthetic files, and on the real DTU 10 MW files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harpy_jax import InputError
from harpy_jax.io import hawc2

HTC = """;a synthetic turbine ; comments everywhere
BEGIN Simulation;
  time_stop 10 ;
end simulation;
begin new_htc_structure;
  begin main_body;   tower 100 m
    name tower ;
    concentrated_mass 2 0.0 1.0 -0.5 1000.0 10.0 20.0 30.0 ; a mass
    begin timoschenko_input;
      filename ./data/tower_st.dat ;
      set 1 2 ;
    end timoschenko_input;
    begin C2_DEF;
      nsec 2;
      sec 1 0 0 0 0 ;
      sec 2 0 0 -100.0 0 ;
    end c2_def;
  end main_body;
  begin main_body;
    name shaft;
    begin c2_def; nsec 2;
      sec 1 0 0 0 0;
      sec 2 0 0 6.0 0;
    end c2_def;
  end main_body;
  begin main_body;
    name hub1;
    begin c2_def;
      nsec 2;
      sec 1 0 0 0 0;
      sec 2 0 0 2.0 0;
    end c2_def;
  end main_body;
  begin main_body;
    name hub2;
    copy_main_body hub1;
  end main_body;
  begin orientation;
    begin base;
      body tower;
      inipos 0 0 0;
      body_eulerang 0 0 0;
    end base;
    begin relative;
      body1 tower last;
      body2 shaft 1;
      body2_eulerang 90.0 0.0 0.0;
      body2_eulerang 6.0 0.0 0.0;   tilt
      mbdy2_ini_rotvec_d1 0.0 0.0 -1.0 0.5;
    end relative;
    begin relative;
      body1 shaft last;
      body2 hub1 1;
      body2_eulerang -90.0 0.0 0.0;
      body2_eulerang 0.0 180.0 0.0;
      body2_eulerang 3.0 0.0 0.0;   cone
    end relative;
  end orientation;
end new_htc_structure;
exit;
begin ignored_after_exit;
"""


def test_read_htc_blocks_lines_comments_case(tmp_path):
    path = tmp_path / "t.htc"
    path.write_text(HTC)
    root = hawc2.read_htc(path)
    assert [b.name for b in root.blocks] == ["simulation", "new_htc_structure"]
    sim = root.block("SIMULATION")
    assert sim.get("time_stop").values == ["10"] and sim.get("time_stop").lineno == 3
    tower = root.block("new_htc_structure").blocks_named("main_body")[0]
    assert tower.get("name").values == ["tower"]
    assert tower.block("c2_def") is not None  # "begin C2_DEF" and "end c2_def" match
    assert [ln.floats(path) for ln in tower.block("c2_def").all("sec")] == [[1, 0, 0, 0, 0], [2, 0, 0, -100.0, 0]]
    # A command after the begin on the same line ("begin c2_def; nsec 2;") is comment, as in HAWC2.
    shaft = root.block("new_htc_structure").blocks_named("main_body")[1]
    assert shaft.block("c2_def").get("nsec") is None


def test_read_htc_rejects_mismatched_end(tmp_path):
    path = tmp_path / "bad.htc"
    path.write_text("begin a;\n begin b;\n end a;\nend a;\n")
    with pytest.raises(InputError) as e:
        hawc2.read_htc(path)
    assert e.value.path == str(path) and e.value.field == "line 3"
    assert "'end b;' closing the block begun on line 2" in e.value.expected


def test_read_htc_rejects_unclosed_block(tmp_path):
    path = tmp_path / "open.htc"
    path.write_text("begin a;\n begin b;\n end b;\n")
    with pytest.raises(InputError) as e:
        hawc2.read_htc(path)
    assert e.value.field == "block 'a'" and "'end a;'" in e.value.expected


def test_main_bodies_and_frames(tmp_path):
    path = tmp_path / "t.htc"
    path.write_text(HTC)
    root = hawc2.read_htc(path)
    bodies = hawc2.main_bodies(root, path)
    assert set(bodies) == {"tower", "shaft", "hub1", "hub2"}
    t = bodies["tower"]
    assert t.st_filename == "./data/tower_st.dat" and t.st_set == (1, 2)
    np.testing.assert_array_equal(t.concentrated_masses, [[2, 0, 1, -0.5, 1000, 10, 20, 30]])
    assert t.length == pytest.approx(100.0)
    np.testing.assert_array_equal(bodies["hub2"].c2_def, bodies["hub1"].c2_def)  # copy_main_body
    frames = hawc2.body_frames(root, bodies, path)
    shaft = frames["shaft"]
    np.testing.assert_allclose(shaft.origin, [0, 0, -100.0])
    # Shaft axis points upwind (−y) and 6 deg up (−z): tilt 6 deg nose up.
    np.testing.assert_allclose(shaft.axes[:, 2], [0, -math.cos(math.radians(6)), -math.sin(math.radians(6))], atol=1e-15)
    hub = frames["hub1"]
    np.testing.assert_allclose(hub.origin, [0, -6 * math.cos(math.radians(6)), -100 - 6 * math.sin(math.radians(6))], atol=1e-12)
    # Cone: the hub axis leans 3 deg out of the rotor plane towards the rotor side (upwind).
    assert math.degrees(math.asin(hub.axes[:, 2] @ shaft.axes[:, 2])) == pytest.approx(3.0, abs=1e-12)
    np.testing.assert_allclose(shaft.initial_rotation, [0, 0, -1])


def test_copy_of_unknown_body_is_an_error(tmp_path):
    path = tmp_path / "t.htc"
    path.write_text(HTC.replace("copy_main_body hub1", "copy_main_body hub9"))
    with pytest.raises(InputError) as e:
        hawc2.main_bodies(hawc2.read_htc(path), path)
    assert e.value.field.startswith("main_body hub2: copy_main_body") and "hub1" in e.value.expected


ST = """#1 a test set
r m x_cg y_cg ri_x ri_y x_sh y_sh E G I_x I_y I_p k_x k_y A pitch x_e y_e
$1 2 flexible
0.0 10 0 0 1 1 0 0 2e11 8e10 1 2 3 0.5 0.5 0.1 0 0 0
5.0 20 0 0 1 1 0 0 2e11 8e10 1 2 3 0.5 0.5 0.1 10 0 0
$2 2 stiff
0.0 10 0 0 1 1 0 0 2e17 8e17 1 2 3 0.5 0.5 0.1 0 0 0
5.0 20 0 0 1 1 0 0 2e17 8e17 1 2 3 0.5 0.5 0.1 0 0 0
"""


def test_read_st_sets_by_number(tmp_path):
    path = tmp_path / "st.dat"
    path.write_text(ST)
    s1, s2 = hawc2.read_st(path, 1, 1), hawc2.read_st(path, 1, 2)
    np.testing.assert_array_equal(s1["m"], [10, 20])
    np.testing.assert_array_equal(s1["pitch"], [0, 10])
    assert s1["E"][0] == 2e11 and s2["E"][0] == 2e17
    with pytest.raises(InputError) as e:
        hawc2.read_st(path, 1, 3)
    assert e.value.field == "set" and "#1 with a subset $3" in e.value.expected


def test_read_ae_and_pc(tmp_path):
    ae = tmp_path / "ae.dat"
    ae.write_text("1\n1 3\n0.0 5.0 100.0 1 ;\n10.0 4.0 50.0 1 ;\n20.0 1.0 24.1 1 ;\n")
    a = hawc2.read_ae(ae)
    np.testing.assert_array_equal(a.r, [0, 10, 20])
    np.testing.assert_array_equal(a.thickness_pct, [100, 50, 24.1])
    pc = tmp_path / "pc.dat"
    pc.write_text("1 test\n2\n1 3 24.1 thin\n-180 0 0.1 0\n0 0.5 0.01 -0.1\n180 0 0.1 0\n2 3 100 cyl\n-180 0 0.6 0\n0 0 0.6 0\n180 0 0.6 0\n")
    p = hawc2.read_pc(pc)
    assert [q.name for q in p] == ["thin", "cyl"] and [q.thickness_pct for q in p] == [24.1, 100.0]
    np.testing.assert_array_equal(p[0].cl, [0, 0.5, 0])


# --------------------------------------------------------------------------------------------------
# The real DTU 10 MW HAWC2 model (../shared).
# --------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dtu_htc(shared):
    path = shared / "DTU_10MW_RWT" / "hawc2_model" / "htc" / "DTU_10MW_RWT_v9_stepwind.htc"
    root = hawc2.read_htc(path)
    bodies = hawc2.main_bodies(root, path)
    return path, root, bodies, hawc2.body_frames(root, bodies, path)


def test_dtu_htc_geometry_and_masses(dtu_htc):
    path, root, bodies, frames = dtu_htc
    # Lengths written in the htc's c2_def blocks (v9, 2017).
    assert bodies["tower"].c2_def[-1, 2] == -115.63
    assert bodies["towertop"].c2_def[-1, 2] == -2.75
    assert bodies["shaft"].c2_def[-1, 2] == 7.1
    assert bodies["hub1"].c2_def[-1, 2] == 2.8
    assert bodies["blade1"].c2_def.shape == (27, 4) and bodies["blade1"].c2_def[-1, 2] == 86.3655
    assert bodies["blade1"].st_set == (1, 1) and bodies["towertop"].st_set == (1, 2)
    # Concentrated masses: nacelle on the towertop, generator (LSS) and hub on the shaft.
    np.testing.assert_array_equal(bodies["towertop"].concentrated_masses[0, 4:], [4.4604e5, 4.106e6, 4.106e5, 4.106e6])
    np.testing.assert_array_equal(bodies["shaft"].concentrated_masses[:, [4, 7]], [[0.0, 3.751e6], [1.0552e5, 3.257e5]])
    shaft_axis = frames["shaft"].axes[:, 2]
    assert math.degrees(math.asin(-shaft_axis[2])) == pytest.approx(5.0, abs=1e-12)  # tilt
    for b in ("blade1", "blade2", "blade3"):
        assert math.degrees(math.asin(frames[b].axes[:, 2] @ shaft_axis)) == pytest.approx(2.5, abs=1e-12)  # cone
    # Rotor centre: 118.38 m + 7.1 sin 5° = 119.0 m, the htc wind's hub height (center_pos0 −119).
    centre = frames["hub1"].origin
    assert -centre[2] == pytest.approx(119.0, abs=2e-3)


def test_dtu_st_ae_pc(shared):
    data = shared / "DTU_10MW_RWT" / "hawc2_model" / "data"
    st = hawc2.read_st(data / "DTU_10MW_RWT_Blade_st.dat", 1, 1)
    assert len(st["r"]) == 51 and st["r"][-1] == 86.366
    # Values as written in the file (set $1, first row): m, E, G, I_p.
    assert (st["m"][0], st["E"][0], st["G"][0], st["I_p"][0]) == (1.1895105466400e03, 1.2612377674200e10, 2.5268066213700e09, 1.0865806875700e01)
    # Set $2 is the stiff copy of $1: the same mass, E and G scaled (×1e7, ×1e9 in the file).
    stiff = hawc2.read_st(data / "DTU_10MW_RWT_Blade_st.dat", 1, 2)
    np.testing.assert_array_equal(stiff["m"], st["m"])
    assert stiff["E"][0] == 1.2612377674200e17 and stiff["G"][0] == 2.5268066213700e18
    # The towertop and shaft files: set $1 flexible, $2 stiff (E = 2.1e11 vs 2.1e17 N/m^2).
    assert hawc2.read_st(data / "DTU_10MW_RWT_Towertop_st.dat", 1, 1)["E"][0] == 2.10e11
    assert hawc2.read_st(data / "DTU_10MW_RWT_Towertop_st.dat", 1, 2)["E"][0] == 2.10e17
    np.testing.assert_array_equal(hawc2.read_st(data / "DTU_10MW_RWT_Towertop_st.dat", 1, 2)["r"], [0.0, 2.75])
    ae = hawc2.read_ae(data / "DTU_10MW_RWT_ae.dat")
    assert len(ae.r) == 40
    assert (ae.r[0], ae.chord[0], ae.thickness_pct[0]) == (0.0, 5.38, 100.0)
    assert (ae.r[-1], ae.chord[-1], ae.thickness_pct[-1]) == (86.366, 0.83354, 24.1)
    pc = hawc2.read_pc(data / "DTU_10MW_RWT_pc.dat")
    assert [p.thickness_pct for p in pc] == [24.1, 30.1, 36.0, 48.0, 60.0, 100.0]
    assert all(len(p.alpha_deg) == 105 for p in pc)
    assert pc[0].name == "FFA-W3-241 (Re=12x10^6)"
    # FFA-W3-241 at alpha = 0 (file line 56): Cl 0.3391, Cd 0.0092, Cm -0.088; at -175 deg line 5.
    k = list(pc[0].alpha_deg).index(0.0)
    assert (pc[0].cl[k], pc[0].cd[k], pc[0].cm[k]) == (0.3391, 0.0092, -0.088)
    assert (pc[0].alpha_deg[1], pc[0].cl[1], pc[0].cd[1], pc[0].cm[1]) == (-175.0, 0.1736, 0.0114, 0.0218)


def test_ae_and_pc_headers_with_free_text(tmp_path):
    # HAWC2 reads its data files list-directed: text after the numbers it needs is ignored
    # (the NREL 5 MW ae file's first line is "1  Chord[m]  T/C[%]  Set no.").
    ae = tmp_path / "ae.txt"
    ae.write_text("1   Chord[m] T/C[%] Set no.\n1 2 Blade\n0.0 3.5 100 1 root\n61.5 1.4 17 1 tip\n")
    a = hawc2.read_ae(ae)
    np.testing.assert_array_equal(a.chord, [3.5, 1.4])
    ae.write_text("1\n1 3\n0.0 3.5 100 1\n61.5 1.4 17 1\n")
    with pytest.raises(InputError) as e:
        hawc2.read_ae(ae)
    assert e.value.field == "set 1" and "3 rows" in e.value.expected
    ae.write_text("1\n1 2\n0.0 3.5 100 1\n61.5 1.4 x 1\n")
    with pytest.raises(InputError) as e:
        hawc2.read_ae(ae)
    assert e.value.field == "set 1" and "4 number(s) at the start of line 4" in e.value.expected


# --------------------------------------------------------------------------------------------------
# The NREL 5 MW and IEA 15 MW HAWC2 models (../shared): the readers are not DTU-specific.
# --------------------------------------------------------------------------------------------------


def test_nrel_5mw_hawc2_model_against_its_elastodyn_deck(shared):
    """The NREL 5 MW's HAWC2 model read by our readers, against the numbers of the OpenFAST
    ElastoDyn deck of the same turbine (openfast_rosco/NREL-5MW/NRELOffshrBsline5MW_Onshore_ElastoDyn.dat):
    TipRad 63, HubRad 1.5, PreCone −2.5 (tips upwind), ShftTilt −5 (nose up), OverHang −5.0191,
    Twr2Shft 1.96256, TowerHt 87.6, HubMass 56780, HubIner 115926, NacMass 240000, NacCMxn 1.9,
    GenIner 534.116 (HSS) with GBRatio 97; and the NREL report's blade mass 17,740 kg
    (Jonkman et al. 2009, NREL/TP-500-38060, table 2-1)."""
    model = shared / "NREL_5MW" / "hawc2_model"
    path = model / "NREL_5MW_reference_wind_turbine_hs2.htc"
    root = hawc2.read_htc(path)
    bodies = hawc2.main_bodies(root, path)
    frames = hawc2.body_frames(root, bodies, path)
    # Five bodies from one st file, by set number.
    assert [bodies[b].st_set for b in ("tower", "towertop", "shaft", "hub1", "blade1")] == [(1, 1), (2, 1), (3, 1), (4, 1), (5, 1)]
    blade_st = hawc2.read_st(model / "data" / "NREL_5MW_st.txt", *bodies["blade1"].st_set)
    assert blade_st["r"][-1] == 61.5
    assert float(np.trapezoid(blade_st["m"], blade_st["r"])) == pytest.approx(17740.0, rel=5e-4)
    assert hawc2.read_st(model / "data" / "NREL_5MW_st.txt", 1, 1)["r"][-1] == pytest.approx(87.6, abs=1e-9)
    # Geometry.
    hub_radius = bodies["hub1"].c2_def[-1, 2]
    assert hub_radius == 1.5 and hub_radius + bodies["blade1"].c2_def[-1, 2] == 63.0
    assert -bodies["tower"].c2_def[-1, 2] == 87.6 and -bodies["towertop"].c2_def[-1, 2] == 1.96256
    assert bodies["shaft"].c2_def[-1, 2] == 5.0191
    axis = frames["shaft"].axes[:, 2]
    assert math.degrees(math.asin(-axis[2])) == pytest.approx(5.0, abs=1e-12)
    for b in ("blade1", "blade2", "blade3"):
        assert math.degrees(math.asin(frames[b].axes[:, 2] @ axis)) == pytest.approx(2.5, abs=1e-12)
    # Masses: nacelle on the towertop, 1.9 m downwind; generator (LSS) and hub on the shaft.
    nac = bodies["towertop"].concentrated_masses[0]
    assert nac[4] == 240000.0 and nac[2] == 1.9
    gen, hub = bodies["shaft"].concentrated_masses
    assert gen[7] == pytest.approx(534.116 * 97**2, rel=1e-9) and (hub[4], hub[7]) == (56780.0, 115926.0)
    # The htc's nacelle yaw inertia is about the nacelle's own centre of mass; ElastoDyn's NacYIner
    # 2.60789e6 is about the yaw axis: the two differ by m d² (d = 1.9 m).
    assert nac[7] + nac[4] * nac[2] ** 2 == pytest.approx(2.60789e6, rel=1e-5)
    # ae (a header line with text) and pc (8 profiles, each −180…180 deg).
    aero = root.block("aero")
    ae = hawc2.read_ae(model / "data" / "NREL_5MW_ae.txt")
    assert aero.get("ae_filename").values == ["./data/NREL_5MW_ae.txt"]
    assert len(ae.r) == 19 and ae.r[-1] == 61.5 and ae.chord[0] == 3.542
    pc = hawc2.read_pc(model / "data" / "NREL_5MW_pc.txt")
    assert [p.thickness_pct for p in pc] == [17.0, 21.0, 25.0, 30.0, 35.0, 40.0, 90.0, 100.0]
    assert all(p.alpha_deg[0] == -180.0 and p.alpha_deg[-1] == 180.0 for p in pc)


def test_iea_15mw_data_files(shared):
    """The IEA 15 MW's HAWC2 data files (its htc uses include files, not read here)."""
    m = shared / "IEA_15MW" / "HAWC2" / "IEA-15-240-RWT"
    ae = hawc2.read_ae(m / "IEA_15MW_RWT_ae.dat")
    st = hawc2.read_st(m / "IEA_15MW_RWT_Blade_st_noFPM.st", 1, 1)
    assert len(ae.r) == 30 and ae.r[-1] == pytest.approx(st["r"][-1], abs=5e-3)  # 117.18 m blade
    pc = hawc2.read_pc(m / "IEA_15MW_RWT_pc.dat")
    assert [p.thickness_pct for p in pc] == [21.1, 24.1, 27.0, 30.1, 33.0, 36.0, 50.0, 100.0]
    assert all(p.alpha_deg[0] == -180.0 and p.alpha_deg[-1] == 180.0 for p in pc)
