"""Any automatic transmission: free members, compound planet sets (stepped planets, Ravigneaux),
redundant consistent constraints, one-way clutches, named ranges, per-gear errors, the new
geometric checks and the gallery of bundled transmissions (issue 10)."""

from __future__ import annotations

import copy
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from gearloss_core import BearingLoss, LossModel, MeshLoss
from gearloss_core.chain import TransmissionModel
from gearloss_core.cli import main
from gearloss_core.evaluation.powerflow import GearTrain
from gearloss_core.gearbox.transmission import (TransmissionError, gallery, gear_label, load_transmission,
                                        parse_gear, transmission_from_dict)

RPM = np.pi / 30


def bundled_doc(name="zf8hp70.toml", sub=""):
    ref = resources.files("gearloss_core").joinpath("data", *( [sub] if sub else []), name)
    return tomllib.loads(ref.read_text(encoding="utf-8"))


# ------------------------------------------------------------------ compound stages: kinematics
def stepped_set(z1=24, z2=36, z3=18, z4=78, inp="s", out="c1", brake="r"):
    """Sun s (z1) meshes planet step pa (z2); step pb (z3), on the same pin, meshes ring r (z4)."""
    return {"stages": [{"name": "ST", "kind": "compound", "planets": 3, "equal_spacing": False,
                        "gears": {"s": {"role": "sun", "teeth": z1},
                                  "pa": {"role": "planet", "teeth": z2},
                                  "pb": {"role": "planet", "teeth": z3},
                                  "r": {"role": "ring", "teeth": z4}},
                        "pins": [["pa", "pb"]],
                        "meshes": [["s", "pa"], ["pb", "r"]]}],
            "configuration": {"input": inp, "output": out},
            "shift_elements": {"X": {"type": "brake", "members": [brake]}},
            "gears": {"1": ["X"]}}


@pytest.mark.parametrize("inp,out,brake,expected", [
    # Willis with the stepped planet's basic ratio i0 = (ω_s−ω_c)/(ω_r−ω_c) = −z2 z4/(z1 z3)
    ("s", "c1", "r", 1 + (36 * 78) / (24 * 18)),
    ("r", "c1", "s", 1 + (24 * 18) / (36 * 78)),
    ("s", "r", "c1", -(36 * 78) / (24 * 18)),
])
def test_stepped_planet_textbook_ratios(inp, out, brake, expected):
    gt = GearTrain(transmission_from_dict(stepped_set(inp=inp, out=out, brake=brake)), 1)
    assert gt.ratio == pytest.approx(expected, rel=1e-12)
    sp = gt.unit_member_speeds()
    assert sp["pa"] == sp["pb"]  # one body


def ravigneaux(inp, out, brakes, zss=28, zsl=35, zr=77, zps=17, zpl=21):
    return {"stages": [{"name": "RV", "kind": "compound", "planets": 3, "equal_spacing": False,
                        "gears": {"ss": {"role": "sun", "teeth": zss},
                                  "sl": {"role": "sun", "teeth": zsl},
                                  "ps": {"role": "planet", "teeth": zps},
                                  "pl": {"role": "planet", "teeth": zpl},
                                  "r": {"role": "ring", "teeth": zr}},
                        "meshes": [["ss", "ps"], ["ps", "pl"], ["sl", "pl"], ["pl", "r"]]}],
            "configuration": {"input": inp, "output": out},
            "shift_elements": {b: {"type": "brake", "members": [b]} for b in brakes},
            "gears": {"1": list(brakes)}}


@pytest.mark.parametrize("inp,out,brakes,expected", [
    # Willis equations of the two trains through the carrier: small sun - short - long - ring
    # (two pinions: (ω_ss−ω_c)/(ω_r−ω_c) = +Zr/Zss) and large sun - long - ring (−Zr/Zsl)
    ("ss", "r", ["c1"], 77 / 28),
    ("sl", "r", ["c1"], -77 / 35),
    ("ss", "r", ["sl"], (28 + 35) / 28 * 77 / (77 + 35)),
    ("c1", "r", ["sl"], 77 / (77 + 35)),
    ("c1", "r", ["ss"], 77 / (77 - 28)),
])
def test_ravigneaux_textbook_ratios(inp, out, brakes, expected):
    gt = GearTrain(transmission_from_dict(ravigneaux(inp, out, brakes)), 1)
    assert gt.ratio == pytest.approx(expected, rel=1e-12)


# ------------------------------------------------------------------ the gallery
#: Published ratios (rounded to 0.01 by their sources, so the tolerance is 0.005 + 1e-9).
#: Sources: each file's header (ford_aod: transmission-math service bulletin; zf6hp26: ZF / Ford
#: 6R80 workshop description; thm440t4: GM, and the bulletin for 1st/2nd; ford_6f35: Ford's
#: 6F35 powerflow description and the 6T40/6T70 family's published ratios).
PUBLISHED = {
    "ford_aod": {1: 2.40, 2: 1.47, 3: 1.00, 4: 0.67, -1: -2.00, "M1": 2.40},
    "zf6hp26": {1: 4.17, 2: 2.34, 3: 1.52, 4: 1.14, 5: 0.87, 6: 0.69, -1: -3.40},
    "thm440t4": {1: 2.92, 2: 1.57, 3: 1.00, 4: 0.70, -1: -2.38, "M1": 2.92},
    # tooth counts not published: fitted (3 tooth ratios -> 7 gear ratios through the layout)
    "ford_6f35": {1: 4.48, 2: 2.87, 3: 1.84, 4: 1.41, 5: 1.00, 6: 0.74, -1: -2.88, "M1": 4.48},
    # tooth counts not published: fitted to 1st/2nd; reverse not published (not checked)
    "torqueflite": {1: 2.45, 2: 1.45, 3: 1.00, "L": 2.45},
    # Wikipedia, "Ford-GM 10-speed automatic transmission", Key Data: Gear Ratios (10R80 /
    # 10L80 / 10L90 row, three decimals); tooth counts not published: fitted (4 tooth ratios ->
    # 11 gear ratios through the gear train of US 9,869,372 B2, claim 1)
    "ford_10r80": {1: 4.696, 2: 2.985, 3: 2.146, 4: 1.769, 5: 1.520, 6: 1.275, 7: 1.000,
                   8: 0.854, 9: 0.689, 10: 0.636, -1: -4.866},
}
ROUNDING = 0.005 + 1e-9
#: Half a unit of the last published digit where a source gives more than two decimals.
ROUNDING_OF = {"ford_10r80": 0.0005 + 1e-9}


def test_gallery_lists_every_bundled_file():
    names = set(gallery())
    assert {"zf8hp70", "ford_aod", "zf6hp26", "thm440t4", "ford_6f35", "torqueflite",
            "ford_10r80"} <= names
    for name in names:
        assert load_transmission(name).source, name


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_gallery_published_ratios(name):
    tr = load_transmission(name)
    assert set(PUBLISHED[name]) <= set(tr.gears)
    for gear, published in PUBLISHED[name].items():
        assert GearTrain(tr, gear).ratio == pytest.approx(
            published, abs=ROUNDING_OF.get(name, ROUNDING)), gear


def test_gallery_exact_ratios_from_tooth_counts():
    """The AOD's bulletin formulas (its tooth counts 30/36/72) hold exactly."""
    tr = load_transmission("ford_aod")
    assert GearTrain(tr, 1).ratio == pytest.approx(72 / 30, rel=1e-12)
    assert GearTrain(tr, 2).ratio == pytest.approx((30 + 36) / 30 * 72 / (72 + 36), rel=1e-12)
    assert GearTrain(tr, 4).ratio == pytest.approx(72 / (72 + 36), rel=1e-12)
    assert GearTrain(tr, -1).ratio == pytest.approx(-72 / 36, rel=1e-12)


def test_10r80_ratios_by_hand_from_willis():
    """Hand solution of the 10R80 gear train (sets k = sun/ring/carrier: PG1 51/89 carrier =
    input, PG2 23/85 carrier = output, PG3 73/119, PG4 45/95; s1 = s4, r1 = s3, r2 = c3 = c4;
    Willis ω_s Zs + ω_r Zr = ω_c (Zs + Zr)):

    - 1st (s1, r4 held, input to s2): set 4 has sun and ring held, so c4 = r2 = 0; set 2 then
      gives ω_out = ω_in 23/108: ratio 108/23;
    - 2nd (s1, r4 held, intermediate joins s2 and s3): r2 = 0, ω_r1 = ω_in 140/89 (set 1 with
      its sun held) = ω_s3 = ω_s2, so ω_out = ω_in (140/89)(23/108);
    - 7th (the four clutches): set 3 and then set 1 turn as a block with the input: 1;
    - 10th (s1 held, intermediate joins s2, s3, r3): set 3 is locked at ω_r1 = ω_in 140/89,
      so set 2 (sun and ring at that speed) too: ratio 89/140;
    - R (s1, r4 held, intermediate joins s2 and r3): c3 = 0, ω_r3 = −ω_s3 73/119 with
      ω_s3 = ω_in 140/89, ω_out = ω_r3 23/108."""
    tr = load_transmission("ford_10r80")
    expected = {1: 108 / 23, 2: 89 * 108 / (140 * 23), 7: 1.0, 10: 89 / 140,
                -1: -(89 * 119 * 108) / (140 * 73 * 23)}
    for gear, ratio in expected.items():
        assert GearTrain(tr, gear).ratio == pytest.approx(ratio, rel=1e-12), gear


def test_10r80_intermediate_shaft_is_a_free_member():
    """The intermediate shaft of the triple-clutch assembly is declared as a free member, in no
    stage: no dummy stage carries it (four stages, each a real simple set); its speed is that
    of what its engaged clutches join (2nd: sun 2 = sun 3 = ring 1 = 140/89 input), and it is
    idle (NaN) in 1st, where no engaged clutch reaches it."""
    tr = load_transmission("ford_10r80")
    assert tr.free_members == ("intermediate",)
    assert [st.name for st in tr.stages] == ["PG1", "PG2", "PG3", "PG4"]
    assert all("intermediate" not in st.members for st in tr.stages)
    assert all(st.kind == "single" for st in tr.stages)
    assert [tuple(g.teeth for g in st.gears if g.role in ("sun", "ring")) for st in tr.stages] \
        == [(51, 89), (23, 85), (73, 119), (45, 95)]
    joined = [m for el in tr.shift_elements.values() if "intermediate" in el.members
              for m in el.members if m != "intermediate"]
    assert sorted(joined) == ["r3", "s2", "s3"]  # the triple-clutch assembly
    second = GearTrain(tr, 2).unit_member_speeds()
    assert second["intermediate"] == pytest.approx(140 / 89, rel=1e-12)
    assert second["s2"] == pytest.approx(second["intermediate"], rel=1e-12)
    assert second["r1"] == pytest.approx(second["intermediate"], rel=1e-12)
    assert np.isnan(GearTrain(tr, 1).unit_member_speeds()["intermediate"])


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_gallery_losses_converge_drive_and_coast(name):
    tr = load_transmission(name)
    model = TransmissionModel(tr)  # the default (EHL) loss model
    speeds, torques = np.meshgrid(np.array([800.0, 3000.0]) * RPM,
                                  np.array([-120.0, -20.0, 30.0, 250.0]))
    for gear in tr.gear_order:
        res = model.solve(gear, speeds.ravel(), torques.ravel(), oil_temperature_c=90.0)
        assert np.all(res.converged), (name, gear)
        scale = np.maximum(np.abs(res.input_power), np.abs(res.output_power))
        balance = res.input_power - res.output_power - res.total_loss
        assert np.all(np.abs(balance) <= 1e-9 * scale), (name, gear, balance)
        transmitted = ~res.freewheeling if res.freewheeling is not None else True
        drive = torques.ravel() > 0
        # every gear transmits drive torque, with a positive loss unless it is direct drive
        # (no mesh moves: no load-dependent loss)
        assert np.all(res.total_loss >= 0), (name, gear)
        if abs(res.ratio - 1.0) > 1e-9:
            assert np.all(res.total_loss[drive & transmitted] > 0), (name, gear)
        assert np.all(transmitted | ~drive), (name, gear)


# ------------------------------------------------------------------ Ravigneaux: count once
class CountingLoss(LossModel):
    """1 W per loaded mesh (per planet branch) and 1 W per planet bearing: a hand count."""

    name = "test-counting"

    def mesh_loss(self, mesh, s):
        on = (np.abs(s.torque_a) > 0) & (s.omega_a != 0)
        one = np.where(on, 1.0, 0.0)
        return MeshLoss(one, np.zeros_like(one), np.ones_like(one), np.ones_like(one))

    def bearing_loss(self, stage, bearing, s):
        one = np.where(s.omega_planet != 0, 1.0, 0.0)
        return BearingLoss(one, np.ones_like(one))


def test_ravigneaux_losses_counted_once_per_mesh_and_bearing():
    """AOD 2nd gear loads all four meshes of the Ravigneaux set (small sun-short pinion,
    short-long pinion, large sun-long pinion, long pinion-ring) and both pinion bearings, in
    3 branches: 3 × 4 + 3 × 2 = 18 W. Two stages sharing the long pinion would count its ring
    mesh and its bearing twice (3 × 5 + 3 × 3 = 24 W)."""
    tr = load_transmission("ford_aod")
    res = TransmissionModel(tr, CountingLoss()).solve(2, 2000 * RPM, 100.0)
    st = res.stages[0]
    assert len(st.meshes) == 4
    assert st.mesh_w[0] == pytest.approx(12.0, rel=1e-12)
    assert st.bearings_w[0] == pytest.approx(6.0, rel=1e-12)
    assert res.load_dependent_loss[0] == pytest.approx(18.0, rel=1e-12)
    assert res.input_power[0] - res.output_power[0] == pytest.approx(
        res.load_dependent_loss[0], rel=1e-9)


def test_compound_bearing_load_includes_every_mesh_on_the_pin():
    """The long pinion's bearing takes the vector sum of its three meshes (large sun, short
    pinion, ring; the sun and ring forces act the same way on it) and its centrifugal force:
    more than the largest single tangential force on it."""
    tr = load_transmission("ford_aod")
    res = GearTrain(tr, 2).solve(2000 * RPM, 100.0)
    st = res.stages[0]
    on_long = [m.tangential_force[0] for m in st.meshes.values() if "p_long" in m.name]
    assert len(on_long) == 3
    assert st.bearing_radial_load_n[0] > max(on_long) > 0


# ------------------------------------------------------------------ redundant constraints
def with_element(doc, gear, name, element):
    doc = copy.deepcopy(doc)
    doc["shift_elements"][name] = element
    doc["gears"][gear] = doc["gears"][gear] + [name]
    return transmission_from_dict(doc)


class ProportionalLoss(LossModel):
    name = "test-proportional"

    def mesh_loss(self, mesh, s):
        p = np.abs(s.torque_a * s.omega_a)
        return MeshLoss(0.01 * p, 0.02 * np.abs(s.omega_a) * (np.abs(s.torque_a) > 0),
                        np.ones_like(p), np.full_like(p, 0.01))

    def bearing_loss(self, stage, bearing, s):
        return BearingLoss(2e-4 * np.abs(s.radial_load * s.omega_planet),
                           np.ones_like(s.omega_planet))


@pytest.mark.parametrize("extra", [
    {"type": "brake", "members": ["s1"]},           # a second brake parallel to A on {s1, s2}
    {"type": "clutch", "members": ["s1", "s2"]},    # a clutch inside one shaft
])
def test_redundant_constraints_same_ratios_and_losses(extra):
    doc = bundled_doc()
    minimal = transmission_from_dict(doc)
    redundant = with_element(doc, "1", "X", extra)
    speeds = np.array([1000.0, 3000.0]) * RPM
    torques = np.array([150.0, -60.0])
    a = TransmissionModel(minimal, ProportionalLoss()).solve(1, speeds, torques)
    b = TransmissionModel(redundant, ProportionalLoss()).solve(1, speeds, torques)
    assert b.ratio == pytest.approx(a.ratio, rel=1e-12)
    np.testing.assert_allclose(b.total_loss, a.total_loss, rtol=1e-9)
    np.testing.assert_allclose(b.output_torque, a.output_torque, rtol=1e-9)
    if extra["type"] == "brake":
        # the documented split: minimum norm, i.e. equal shares of the parallel brakes
        np.testing.assert_allclose(b.brake_torques["A"] + b.brake_torques["X"],
                                   a.brake_torques["A"], rtol=1e-9)
        np.testing.assert_allclose(b.brake_torques["A"], b.brake_torques["X"], rtol=1e-9)


def test_redundant_clutch_in_a_locked_stage():
    """8-speed gear 6 (C, D, E: direct drive) with a clutch from the input c2 to the output c4,
    which closes a loop already closed: the split between it and the locked stages is
    indeterminate, the result is not."""
    doc = bundled_doc()
    minimal = transmission_from_dict(doc)
    redundant = with_element(doc, "6", "X", {"type": "clutch", "members": ["c2", "c4"]})
    a = TransmissionModel(minimal, ProportionalLoss()).solve(6, 2000 * RPM, 150.0)
    b = TransmissionModel(redundant, ProportionalLoss()).solve(6, 2000 * RPM, 150.0)
    assert b.ratio == pytest.approx(a.ratio, rel=1e-12) == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(b.total_loss, a.total_loss, rtol=1e-9, atol=1e-12)


def test_inconsistent_and_under_constrained_still_refused():
    doc = bundled_doc()
    doc["gears"]["2"] = ["A", "B", "C", "E"]  # locks the input
    tr = transmission_from_dict(doc)
    with pytest.raises(TransmissionError, match=r"gear 2 .*over-constrained"):
        GearTrain(tr, 2)
    doc["gears"]["2"] = ["A", "B"]
    tr = transmission_from_dict(doc)
    with pytest.raises(TransmissionError, match=r"gear 2 \(A\+B\): under-constrained"):
        GearTrain(tr, 2)


# ------------------------------------------------------------------ one-way clutches
def test_sprag_freewheels_in_coast_and_drives_in_drive():
    tr = load_transmission("ford_aod")
    model = TransmissionModel(tr)
    res = model.solve(1, np.array([2000.0, 2000.0]) * RPM, np.array([100.0, -50.0]))
    assert list(res.freewheeling) == [False, True]
    assert list(res.one_way_engaged["OWC_LOW"]) == [True, False]
    assert res.output_torque[0] == pytest.approx(100.0 * 2.4, rel=0.05)
    assert res.output_torque[1] == 0.0 and res.input_torque[1] == 0.0
    assert res.total_loss[1] == 0.0
    assert res.point(1)["freewheeling"] is True
    assert res.point(1)["one_way"] == {"OWC_LOW": "overrunning"}
    # the sprag pushes in its free direction only: torque on c1 >= 0 (it locks negative)
    assert res.brake_torques["OWC_LOW"][0] > 0


def test_band_gives_engine_braking_where_the_sprag_overruns():
    tr = load_transmission("ford_aod")
    res = TransmissionModel(tr).solve("M1", np.array([2000.0, 2000.0]) * RPM,
                                      np.array([100.0, -50.0]))
    assert not res.freewheeling.any()
    assert list(res.one_way_engaged["OWC_LOW"]) == [True, False]
    assert res.output_torque[1] < 0  # engine braking through the low-reverse band
    assert res.brake_torques["OWC_LOW"][1] == 0.0


def test_sprag_overruns_by_kinematics():
    """AOD 3rd: the intermediate one-way clutch turns freely (the set is locked)."""
    tr = load_transmission("ford_aod")
    train = GearTrain(tr, 3)
    assert train.released == {"OWC_INT"}
    res = train.solve(2000 * RPM, 100.0)
    assert not res.one_way_engaged["OWC_INT"][0]


def test_one_way_rejections():
    doc = bundled_doc("ford_aod.toml", "gallery")
    del doc["shift_elements"]["OWC_LOW"]["locks"]
    with pytest.raises(TransmissionError, match=r"shift element OWC_LOW: a one-way clutch needs "
                                                r"locks = \"negative\" or \"positive\""):
        transmission_from_dict(doc)
    doc = bundled_doc("ford_aod.toml", "gallery")
    doc["shift_elements"]["LR"]["locks"] = "negative"
    with pytest.raises(TransmissionError, match=r"'locks' is only for type = \"one_way\""):
        transmission_from_dict(doc)


# ------------------------------------------------------------------ named ranges
def test_named_gears():
    assert parse_gear("M1") == "M1" and parse_gear("2nd-manual") == "2nd-manual"
    assert parse_gear("r") == -1 and parse_gear("R2") == -2 and parse_gear("n") == 0
    assert gear_label("L") == "L" and gear_label(-2) == "R2"
    with pytest.raises(TransmissionError, match=r"cannot read gear '1 st'"):
        parse_gear("1 st")
    tr = load_transmission("ford_aod")
    assert tr.numbered_gears == (1, 2, 3, 4, -1)
    assert tr.gear_order == (1, 2, 3, 4, -1, "M1")
    assert GearTrain(tr, "m1").gear == "M1"
    doc = bundled_doc("ford_aod.toml", "gallery")
    doc["gears"]["m1"] = ["FWD", "LR"]
    with pytest.raises(TransmissionError, match=r"gear 'm1' defined twice"):
        transmission_from_dict(doc)


def test_cli_solve_named_range_and_transmissions(capsys):
    assert main(["solve", "--transmission", "ford_aod", "--gear", "M1", "--speed-rpm", "2000",
                 "--torque-nm", "-50", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["gear"] == "M1" and d["one_way"] == {"OWC_LOW": "overrunning"}
    assert main(["transmissions"]) == 0
    out = capsys.readouterr().out
    for name in PUBLISHED:
        assert name in out


# ------------------------------------------------------------------ per-gear errors
def test_bad_gear_does_not_block_the_others(tmp_path, capsys):
    text = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('"2" = ["A", "B", "E"]', '"2" = ["A", "B"]'))
    tr = load_transmission(path)
    with pytest.raises(TransmissionError, match=r"gear 2 \(A\+B\): under-constrained"):
        GearTrain(tr, 2)
    assert GearTrain(tr, 3).ratio == pytest.approx(2.1, abs=0.005)  # paper's 3rd (rounded)
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "error: gear 2 (A+B): under-constrained" in out
    assert out.count("error: ") == 1 and " 2.1039" in out
    assert main(["check", "zf6hp26", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["gears"]
    assert [r["gear"] for r in rows] == ["1", "2", "3", "4", "5", "6", "R"]
    assert all(r["error"] is None for r in rows)


# ------------------------------------------------------------------ free members
def test_free_member_as_input_and_rejections():
    tr = load_transmission("ford_aod")
    assert tr.input == "input" and "input" in tr.free_members
    sp = GearTrain(tr, 1).unit_member_speeds()
    assert sp["input"] == sp["s_fwd"] == 1.0
    doc = bundled_doc("ford_aod.toml", "gallery")
    doc["configuration"]["free_members"].append("c1")
    with pytest.raises(TransmissionError, match=r"free member 'c1': the name is already used by "
                                                r"stage RAV"):
        transmission_from_dict(doc)


# ------------------------------------------------------------------ new rejections
def compound_doc(**changes):
    doc = bundled_doc("ford_aod.toml", "gallery")
    st = doc["stages"][0]
    for k, v in changes.items():
        st[k] = v
    return doc


@pytest.mark.parametrize("change,match", [
    ({"meshes": [["s_fwd", "p_short"], ["p_short", "p_long"], ["s_rev", "ring"]]},
     r"a ring cannot mesh a sun \(s_rev-ring\); meshes are sun-planet, planet-planet or "
     r"planet-ring"),
    ({"meshes": [["s_fwd", "p_short"], ["p_short", "p_x"]]}, r"unknown gear 'p_x'"),
    ({"meshes": [["s_fwd", "p_short"], ["p_short", "p_long"], ["p_long", "ring"]]},
     r"gear\(s\) s_rev take part in no mesh"),
    ({"meshes": [["s_fwd", "p_short"], ["s_rev", "p_long"], ["p_long", "ring"]]},
     r"planet p_short meshes only one gear"),
    ({"pins": [["p_short", "ring"]]}, r"pins: 'ring' is not a planet gear"),
    ({"pins": [["p_short", "p_long"]]}, r"p_short and p_long are on one pin and cannot mesh"),
    ({"meshes": [["s_fwd", "p_short"], ["p_short", "s_fwd"]]}, r"s_fwd listed twice"),
    ({"gears": {}}, r"a compound stage needs a \[stages.gears\] table"),
    ({"planets": 4}, r"4 equally spaced planets need z ω/\(N ω_c\) integer"),
    ({"planet": {"teeth": 18}}, r"unknown field\(s\) \['planet'\]"),
])
def test_compound_rejections(change, match):
    with pytest.raises(TransmissionError, match=match):
        transmission_from_dict(compound_doc(**change))


def test_duplicate_member_names_rejected():
    doc = bundled_doc("zf6hp26.toml", "gallery")
    doc["stages"][1]["gears"]["s1"] = doc["stages"][1]["gears"].pop("s_small")
    doc["stages"][1]["meshes"][0]["gears"] = ["s1", "p_short"]
    with pytest.raises(TransmissionError, match=r"member name 's1' is used by stage PS1 and by "
                                                r"stage RAV"):
        transmission_from_dict(doc)


def test_double_planet_assembly_condition():
    doc = {"stages": [{"name": "D", "kind": "double", "planets": 4,
                       "sun": {"teeth": 30}, "planet": {"teeth": 15},
                       "outer_planet": {"teeth": 16}, "ring": {"teeth": 91}}],
           "configuration": {"input": "s1", "output": "r1"},
           "shift_elements": {"X": {"type": "brake", "members": ["c1"]}}, "gears": {"1": ["X"]}}
    with pytest.raises(TransmissionError, match=r"4 equally spaced planets need \(Zr - Zs\)/N "
                                                r"integer, got \(91 - 30\)/4"):
        transmission_from_dict(doc)
    doc["stages"][0]["ring"]["teeth"] = 90  # (90 - 30)/4 = 15
    transmission_from_dict(doc)


def test_planet_tip_circles_must_clear():
    """Six planets on the 8-speed's RS4 (orbit 49.78 mm, planet tips 61.47 mm): neighbours'
    centres 2 · 49.78 · sin(30°) = 49.78 mm apart < 61.47 mm."""
    doc = bundled_doc()
    doc["stages"][3]["planets"] = 6
    doc["stages"][3]["equal_spacing"] = False
    with pytest.raises(TransmissionError, match=r"stage 4 \(RS4\): 6 planets do not fit: the tip "
                                                r"circles of p4 and the neighbouring branch's p4 "
                                                r"overlap \(centre distance 49.78 mm"):
        transmission_from_dict(doc)
    doc["stages"][3]["planets"] = 4
    transmission_from_dict(doc)


def test_idle_free_shaft_speed_is_undetermined_and_drags_nothing():
    """AOD reverse: no engaged element joins the one-way clutch's race (a free member) to the
    train: its speed is NaN, an open clutch on it drags nothing, the energy balance holds."""
    doc = bundled_doc("ford_aod.toml", "gallery")
    pack = {"interfaces": 6, "inner_radius_mm": 60.0, "outer_radius_mm": 75.0,
            "clearance_mm": 0.15, "cooling_flow_l_min": 1.0}
    doc["shift_elements"]["INT"]["drag"] = pack
    doc["shift_elements"]["DIR"]["drag"] = pack
    res = TransmissionModel(transmission_from_dict(doc), scope="total").solve(
        -1, np.array([200.0, 300.0]), np.array([100.0, -40.0]))
    assert np.all(np.isnan(res.member_speeds["race"]))
    assert np.all(res.spin.elements["INT"].power_w == 0.0)
    assert np.all(res.spin.elements["DIR"].power_w > 0.0)  # input vs carrier: real slip
    scale = np.abs(res.input_power)
    np.testing.assert_array_less(np.abs(res.input_power - res.output_power - res.total_loss),
                                 1e-9 * scale)


def test_drive_cycle_samples_in_a_bad_gear_get_its_error(tmp_path):
    text = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('"2" = ["A", "B", "E"]', '"2" = ["A", "B"]'))
    model = TransmissionModel(load_transmission(path), "none")
    sol = model.solve_samples([1, 2, 3], [200.0] * 3, [100.0] * 3, 90.0)
    assert list(sol.valid) == [True, False, True]
    assert "under-constrained" in str(sol.reason[1])


def test_parallel_planetary_sets_are_refused_as_indeterminate():
    """Two sets joined sun to sun, carrier to carrier and ring to ring: the load split between
    them (through moving meshes) is statically indeterminate, and so would be their losses."""
    st = {"kind": "single", "planets": 3, "sun": {"teeth": 30}, "planet": {"teeth": 21},
          "ring": {"teeth": 72}}
    doc = {"stages": [dict(st, name="A"), dict(st, name="B")],
           "configuration": {"connections": [["s1", "s2"], ["c1", "c2"], ["r1", "r2"]],
                             "input": "s1", "output": "c1"},
           "shift_elements": {"X": {"type": "brake", "members": ["r1"]}}, "gears": {"1": ["X"]}}
    tr = transmission_from_dict(doc)
    with pytest.raises(TransmissionError, match=r"gear 1 \(X\): statically indeterminate: the "
                                                r"load shared by .* passes through the moving "
                                                r"mesh\(es\) A sun-planet"):
        GearTrain(tr, 1)


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d["stages"][0]["gears"].update(c1={"role": "sun", "teeth": 30}),
     r"gears.c1: 'c1' is the carrier's name"),
    (lambda d: d["stages"][0]["gears"]["s_fwd"].update(role="annulus"),
     r"role must be 'sun', 'planet' or 'ring', got 'annulus'"),
    (lambda d: d["stages"][0].update(pins=[["p_short"]]),
     r"each entry of 'pins' lists the two or more planet gears of one stepped planet"),
    (lambda d: d["stages"][0].update(meshes=[["s_fwd", "s_fwd"]]),
     r"meshes: a mesh joins two different gears"),
    (lambda d: d["stages"][0].update(meshes=[{"gears": ["s_fwd", "p_short"], "cd": 1}]),
     r"unknown field\(s\) \['cd'\]"),
    (lambda d: d["configuration"].update(free_members="input"),
     r"free_members must be a list of member names"),
    (lambda d: d["shift_elements"]["OWC_LOW"].update(members=["c1", "ring", "s_fwd"]),
     r"a one-way clutch holds one member to the housing or acts between two"),
    (lambda d: d["stages"][0]["gears"].update(
        s_fwd={"role": "sun", "teeth": 30}, p_short={"role": "sun", "teeth": 18}),
     r"a sun cannot mesh a sun|meshes only one gear|a compound stage needs"),
])
def test_more_rejections(mutate, match):
    doc = bundled_doc("ford_aod.toml", "gallery")
    mutate(doc)
    with pytest.raises(TransmissionError, match=match):
        transmission_from_dict(doc)


def test_unknown_bundled_name_and_named_gear():
    with pytest.raises(TransmissionError, match=r"transmission file not found: no_such_box \(nor "
                                                r"a bundled transmission: zf8hp70, "):
        load_transmission("no_such_box")
    with pytest.raises(TransmissionError, match=r"unknown gear L \(known: 1, 2, 3, 4, R, M1\)"):
        GearTrain(load_transmission("ford_aod"), "L")


def test_node_message_says_freewheeling():
    from gearloss_ros.loss_message import FREEWHEELING, loss_fields

    res = TransmissionModel("ford_aod").solve(1, np.array([200.0, 200.0]),
                                              np.array([100.0, -50.0]))
    assert loss_fields(res, 0)["status"] == "ok"
    fw = loss_fields(res, 1)
    assert fw["status"] == FREEWHEELING and fw["valid"] and fw["output_torque"] == 0.0


def test_band_parallel_to_sprag_same_losses_as_sprag_alone():
    """AOD M1 in drive: the low-reverse band and the planetary one-way clutch hold the carrier
    together (split by the minimum-norm rule: half each); losses and output torque are those of
    D1, where the one-way clutch holds alone."""
    model = TransmissionModel("ford_aod")
    w, t = np.array([1500.0, 4000.0]) * RPM, np.array([80.0, 250.0])
    d1, m1 = model.solve(1, w, t), model.solve("M1", w, t)
    np.testing.assert_allclose(m1.total_loss, d1.total_loss, rtol=1e-9)
    np.testing.assert_allclose(m1.output_torque, d1.output_torque, rtol=1e-9)
    np.testing.assert_allclose(m1.brake_torques["LR"], m1.brake_torques["OWC_LOW"], rtol=1e-9)
    np.testing.assert_allclose(m1.brake_torques["LR"] + m1.brake_torques["OWC_LOW"],
                               d1.brake_torques["OWC_LOW"], rtol=1e-9)


@pytest.mark.parametrize("name", ["torqueflite", "ford_aod"])
def test_sample_series_of_a_box_with_named_gears(name):
    """A box with named range gears ("L", "M1") evaluates its numbered gears from a sample series
    like any other: the verdict and the evaluator ignore the names (an integer gear signal cannot
    select them), answers equal the single-point solve, and unknown numbers are still refused."""
    from gearloss_core.gearbox.validity import Status, check_samples

    tm = TransmissionModel(load_transmission(name), "ehl")
    named = [g for g in tm.transmission.gears if isinstance(g, str)]
    assert named, f"{name} has no named gear"
    gears = np.array([1, 2, -1, 9])
    w, t = np.full(4, 200.0), np.full(4, 120.0)
    verdict = check_samples(tm.limits, gears, w, t, np.full(4, 80.0), tm.transmission.gears)
    assert verdict.valid.tolist() == [True, True, True, False]
    assert verdict.status[3] == Status.UNKNOWN_GEAR
    res = tm.exact.evaluate(gears, w, t, 80.0)
    assert res.valid.tolist() == [True, True, True, False]
    for i, g in enumerate(gears[:3]):
        one = tm.solve(int(g), 200.0, 120.0, oil_temperature_c=80.0)
        assert res.total_loss[i] == pytest.approx(float(one.total_loss[0]), rel=1e-9)
