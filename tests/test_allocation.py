"""Loss-torque allocation ("paper" Eq. 11 vs "carrier" frame couple) and the constant-efficiency
mesh model, against closed-form efficiencies of planetary trains derived by hand with the
basic-ratio (Willis) method.

Basic-ratio method (Müller 1982; Pennestri & Freudenstein 1993): in the carrier frame a stage is
a fixed-axis train between its central members A (sun) and B (ring), basic ratio
i0 = (ω_A − ω_C)/(ω_B − ω_C) (−Zr/Zs single planet, +Zr/Zs double planet) and basic efficiency
η0 (product of its mesh efficiencies in series). External torques satisfy T_A + T_B + T_C = 0
and, in the carrier frame, the driven member receives η0 times the power of the driving one:
T_B = −η0^s i0 T_A with s = +1 if A drives (T_A (ω_A − ω_C) > 0 in the lossless flow) and
s = −1 if B drives. Everything below follows from these lines; none of it calls the solver.

The solver's rules that make the comparison exact: only stages loaded in the lossless flow lose
power and the driving gear of each mesh is taken from the lossless flow (paper assumption (i)).
Every stage below carries torque and relative motion, and no loss here is large enough to
reverse a carrier-frame power flow, so the closed forms use the same directions.
"""

import math

import numpy as np
import pytest

from gearloss_core import load_transmission
from gearloss_core.chain import TransmissionModel
from gearloss_core.losses.constant_efficiency import ConstantEfficiencyModel
from gearloss_core.losses.lossmodel import BearingOperatingState, MeshOperatingState
from gearloss_core.losses.registry import get_loss_model
from gearloss_core.evaluation.powerflow import ConvergenceError
from gearloss_core.gearbox.transmission import transmission_from_dict
from test_powerflow import simple_set

RPM = math.pi / 30
TIGHT = 1e-12  # N·m: torque tolerance for 1e-9 comparisons with closed forms


def model(tr, allocation, sp=0.98, pp=0.98, rp=0.98, **kw):
    return TransmissionModel(tr, "constant-efficiency", loss_allocation=allocation,
                             torque_tolerance=kw.pop("tol", TIGHT), max_iterations=kw.pop("max_iterations", 100),
                             sun_planet_efficiency=sp, planet_planet_efficiency=pp,
                             ring_planet_efficiency=rp, **kw)


# ------------------------------------------------------------------ the hand method
def willis_efficiency(i0: float, eta0: float, inp: str, out: str, held: str,
                      coast: bool = False) -> float:
    """Efficiency of one stage with members 'A' (sun), 'B' (ring), 'C' (carrier) by the
    basic-ratio method (module docstring). Drive: P_out/P_in; coast (the output drives):
    P_in/P_out, as :attr:`PowerFlowResult.efficiency` defines it."""
    # speeds: ω_in = 1, ω_held = 0, Willis: ω_A − ω_C = i0 (ω_B − ω_C)
    w = {held: 0.0, inp: 1.0}
    if out == "A":
        w["A"] = w["C"] + i0 * (w["B"] - w["C"])
    elif out == "B":
        w["B"] = w["C"] + (w["A"] - w["C"]) / i0
    else:
        w["C"] = (w["A"] - i0 * w["B"]) / (1 - i0)
    t_in = -1.0 if coast else 1.0

    def torques(k):  # T_B = k T_A, T_C = −(1 + k) T_A, scaled to T_inp = t_in
        unit = {"A": 1.0, "B": k, "C": -(1.0 + k)}
        return {m: v * t_in / unit[inp] for m, v in unit.items()}

    lossless = torques(-i0)
    s = 1 if lossless["A"] * (w["A"] - w["C"]) > 0 else -1
    t = torques(-(eta0 ** s) * i0)
    p_in = t[inp] * w[inp]
    p_out = -t[out] * w[out]
    return p_in / p_out if coast else p_out / p_in


def test_hand_method_reproduces_the_textbook_formulas():
    """The helper against the six simple-set formulas written out by hand (u = Zr/Zs)."""
    u, e = 2.4, 0.95
    i0 = -u
    expected = {("A", "C", "B"): (1 + e * u) / (1 + u),        # sun in, carrier out, ring held
                ("C", "A", "B"): (1 + u) / (1 + u / e),        # carrier in, sun out
                ("B", "C", "A"): (u + e) / (1 + u),            # ring in, carrier out, sun held
                ("C", "B", "A"): e * (1 + u) / (1 + e * u),    # carrier in, ring out
                ("A", "B", "C"): e, ("B", "A", "C"): e}       # carrier held: fixed-axis train
    for (inp, out, held), eta in expected.items():
        assert willis_efficiency(i0, e, inp, out, held) == pytest.approx(eta, rel=1e-14)


# ------------------------------------------------------------------ the issue's example
def test_issue_example_sun_ring_held():
    """Zs 48, Zp 24, Zr 96, ring held, 2 % per mesh: η = (1 + η_c u)/(1 + u) = 0.973600 (sun in)
    and (1 + u)/(1 + u/η_c) = 0.973247 (carrier in), u = 2, η_c = 0.98²."""
    u, ec = 2.0, 0.98 ** 2
    closed = {("s1", "c1"): (1 + ec * u) / (1 + u), ("c1", "s1"): (1 + u) / (1 + u / ec)}
    assert closed[("s1", "c1")] == pytest.approx(0.973600, abs=5e-7)
    assert closed[("c1", "s1")] == pytest.approx(0.973247, abs=5e-7)
    # paper allocation, as measured (and as reported in the issue): 0.973423 and 0.972973
    paper_measured = {("s1", "c1"): 0.973423, ("c1", "s1"): 0.972973}
    for (inp, out), eta in closed.items():
        tr = transmission_from_dict(simple_set(zs=48, zp=24, zr=96, planets=4, inp=inp, out=out))
        carrier = model(tr, "carrier").solve(1, 200.0, 50.0)
        paper = model(tr, "paper").solve(1, 200.0, 50.0)
        assert carrier.efficiency[0] == pytest.approx(eta, abs=1e-9)
        assert paper.efficiency[0] == pytest.approx(paper_measured[(inp, out)], abs=5e-7)


# ------------------------------------------------------------------ simple and double planet
SIX = [("A", "C", "B"), ("C", "A", "B"), ("B", "C", "A"), ("C", "B", "A"), ("A", "B", "C"),
       ("B", "A", "C")]
MEMBER = {"A": "s1", "B": "r1", "C": "c1"}


@pytest.mark.parametrize("coast", [False, True], ids=["drive", "coast"])
@pytest.mark.parametrize("inp,out,held", SIX)
def test_simple_set_six_combinations(inp, out, held, coast):
    zs, zp, zr = 30, 20, 70
    tr = transmission_from_dict(simple_set(zs=zs, zp=zp, zr=zr, planets=4, inp=MEMBER[inp],
                                           out=MEMBER[out], brake=MEMBER[held]))
    sp, rp = 0.985, 0.975  # different per kind: the model must use each where it belongs
    eta = willis_efficiency(-zr / zs, sp * rp, inp, out, held, coast)
    torque = -40.0 if coast else 40.0
    res_c = model(tr, "carrier", sp=sp, rp=rp).solve(1, 300.0, torque)
    res_p = model(tr, "paper", sp=sp, rp=rp).solve(1, 300.0, torque)
    assert res_c.efficiency[0] == pytest.approx(eta, abs=1e-9)
    for res in (res_c, res_p):
        assert res.converged.all()
        assert abs(res.input_power[0] - res.output_power[0] - res.total_loss[0]) <= \
            1e-9 * abs(res.input_power[0])
    if held == "C":  # carrier fixed: the carrier frame is the ground frame, both rules agree
        assert res_p.efficiency[0] == pytest.approx(eta, abs=1e-9)
    else:  # Eq. 11a differs (measured: up to ~1.5 % of the loss, see PAPER_VS_CLOSED below)
        assert res_p.efficiency[0] != pytest.approx(eta, abs=1e-7)


@pytest.mark.parametrize("inp,out,held", SIX)
def test_double_planet_set_six_combinations(inp, out, held):
    zs, zp, zq, zr = 30, 15, 16, 90
    tr = transmission_from_dict(simple_set(kind="double", zs=zs, zp=zp, zq=zq, zr=zr, planets=3,
                                           inp=MEMBER[inp], out=MEMBER[out],
                                           brake=MEMBER[held]))
    sp, pp, rp = 0.985, 0.98, 0.99  # three meshes in series: η0 = η_sp η_pp η_rp
    eta = willis_efficiency(+zr / zs, sp * pp * rp, inp, out, held)
    res = model(tr, "carrier", sp=sp, pp=pp, rp=rp).solve(1, 300.0, 40.0)
    assert res.efficiency[0] == pytest.approx(eta, abs=1e-9)
    paper = model(tr, "paper", sp=sp, pp=pp, rp=rp).solve(1, 300.0, 40.0)
    assert abs(paper.input_power[0] - paper.output_power[0] - paper.total_loss[0]) <= \
        1e-9 * abs(paper.input_power[0])


# ------------------------------------------------------------------ two-stage compound trains
def two_stage(stage_a: dict, stage_b: dict, connections, inp, out, brake) -> dict:
    a = simple_set(**stage_a)["stages"][0]
    b = simple_set(**stage_b)["stages"][0]
    a["name"], b["name"] = "A", "B"
    b["equal_spacing"] = False
    return {"stages": [a, b],
            "configuration": {"connections": connections, "input": inp, "output": out},
            "shift_elements": {"X": {"type": "brake", "members": [brake]}}, "gears": {"1": ["X"]}}


@pytest.mark.parametrize("coast", [False, True], ids=["drive", "coast"])
def test_two_stage_power_split_closed_form(coast):
    """Both suns on the input, carrier 1 drives ring 2, ring 1 held, carrier 2 is the output.

    Hand derivation (no textbook example with a published efficiency could be retrieved for
    a train this format can describe, so the closed form is derived in full): per stage
    T_r = k T_s, T_c = −(1 + k) T_s with k = u η0 when the sun drives in the carrier frame (drive)
    and k = u/η0 when it is driven (coast). Input shaft T = T_s1 + T_s2; the free shaft
    c1 = r2: (1 + k1) T_s1 = k2 T_s2; output torque (1 + k2) T_s2; ω_c2/ω_s =
    (1 + u1 + u2)/((1 + u1)(1 + u2)). Hence
    P_out/P_in = (1 + k1)(1 + k2)(1 + u1 + u2) / ((1 + k1 + k2)(1 + u1)(1 + u2)).
    """
    doc = two_stage(dict(zs=36, zp=18, zr=72, planets=3), dict(zs=30, zp=24, zr=78, planets=4),
                    [["s1", "s2"], ["c1", "r2"]], "s1", "c2", "r1")
    tr = transmission_from_dict(doc)
    u1, u2 = 72 / 36, 78 / 30
    e1, e2 = 0.985 * 0.975, 0.985 * 0.975
    k1, k2 = (u1 / e1, u2 / e2) if coast else (u1 * e1, u2 * e2)
    ratio = (1 + k1) * (1 + k2) * (1 + u1 + u2) / ((1 + k1 + k2) * (1 + u1) * (1 + u2))
    eta = 1 / ratio if coast else ratio
    m = model(tr, "carrier", sp=0.985, rp=0.975)
    assert m.ratio(1) == pytest.approx((1 + u1) * (1 + u2) / (1 + u1 + u2), rel=1e-12)
    res = m.solve(1, 300.0, -60.0 if coast else 60.0)
    assert all(st.loaded[0] for st in res.stages)
    assert res.efficiency[0] == pytest.approx(eta, abs=1e-9)
    paper = model(tr, "paper", sp=0.985, rp=0.975).solve(1, 300.0, -60.0 if coast else 60.0)
    assert abs(paper.input_power[0] - paper.output_power[0] - paper.total_loss[0]) <= \
        1e-9 * abs(paper.input_power[0])


def slow_ring_train():
    """Carriers 1 and 2 on the input, suns joined, ring 1 held, ring 2 the output. Stage 1 is an
    overdrive (ω_s = (1 + u1) ω_in); ring 2 turns at ω_in (1 − u1/u2) = 1 % of the input with
    u1 = 2, u2 = 200/99, while its carrier spins at the input speed. Ring 2 drives its mesh in
    the carrier frame: Eq. 11a puts −N P̂/ω_r2 on it."""
    return transmission_from_dict(two_stage(
        dict(zs=36, zp=18, zr=72, planets=3), dict(zs=99, zp=50, zr=200, planets=3),
        [["c1", "c2"], ["s1", "s2"]], "c1", "r2", "r1"))


def slow_ring_closed_form(u1, u2, eta0):
    """Shaft s1 = s2 carries no external torque: T_s1 = −T_s2 = −t. Stage 1 (sun drives in the
    carrier frame): T_c1 = (1 + u1 η0) t; stage 2 (ring drives): T_r2 = (u2/η0) t,
    T_c2 = −(1 + u2/η0) t. Input T_c1 + T_c2 = (u1 η0 − u2/η0) t, output −T_r2, speed ratio
    (u2 − u1)/u2, so η = (u2 − u1)/(u2 − u1 η0²)."""
    return (u2 - u1) / (u2 - u1 * eta0 ** 2)


def test_slow_central_member_converges_with_carrier_allocation():
    tr = slow_ring_train()
    u1, u2 = 2.0, 200 / 99
    speeds = model(tr, "carrier").train(1).unit_member_speeds()
    assert speeds["r2"] == pytest.approx(0.01, rel=1e-12) and speeds["c2"] == 1.0
    eta_mesh = 0.99
    closed = slow_ring_closed_form(u1, u2, eta_mesh ** 2)
    t_out = 10.0 * 100.0  # the paper prescribes the output torque
    m = model(tr, "carrier", sp=eta_mesh, rp=eta_mesh, max_iterations=50)
    res = m.solve(1, 200.0, output_torque=t_out)
    assert res.converged[0] and res.point_iterations[0] <= 15  # measured: 8
    assert res.efficiency[0] == pytest.approx(closed, abs=1e-9)  # 0.20404
    # Eq. 11a: the loss torque on the slow ring is ~99 × the carrier-frame one; the fixed-point
    # gain (1/η − 1) ω'/ω ≈ 1 and the iteration does not settle (measured: residual ≈ 480 N·m
    # after 200 iterations).
    with pytest.raises(ConvergenceError):
        model(tr, "paper", sp=eta_mesh, rp=eta_mesh, max_iterations=50).solve(
            1, 200.0, output_torque=t_out)
    # at 0.5 % per mesh both converge, Eq. 11a slowly and to a different efficiency
    # (measured: paper 0.2027 in 81 iterations, carrier 0.3372 = closed form in 7)
    eta_mesh = 0.995
    closed = slow_ring_closed_form(u1, u2, eta_mesh ** 2)
    carrier, paper = (model(tr, a, sp=eta_mesh, rp=eta_mesh, tol=1e-9).solve(
        1, 200.0, output_torque=t_out) for a in ("carrier", "paper"))
    assert carrier.efficiency[0] == pytest.approx(closed, abs=1e-9)
    assert carrier.point_iterations[0] < paper.point_iterations[0]
    assert abs(paper.efficiency[0] - closed) > 0.1


# ------------------------------------------------------------------ energy balance, 8-speed
@pytest.mark.parametrize("allocation", ["paper", "carrier"])
@pytest.mark.parametrize("gear", [1, 2, 5, 8, -1])
def test_energy_balance_8speed_ehl(allocation, gear):
    tm = TransmissionModel(load_transmission(), "ehl", loss_allocation=allocation)
    speeds = np.array([1000.0, 2250.0, 4000.0]) * RPM
    torques = np.array([150.0, -100.0, 300.0])  # -100: coast (the output drives)
    res = tm.solve(gear, speeds, torques)
    assert res.converged.all()
    assert np.all(res.total_loss > 0)
    err = np.abs(res.input_power - res.output_power - res.total_loss)
    assert np.all(err <= 1e-9 * np.abs(res.input_power))
    assert res.loss_allocation == allocation
    # Moment balance of the whole train about its axis: input, output and brake reactions
    # (the external torques of all central members and carriers) sum to zero when every loss
    # is a couple inside its stage ("carrier"). Eq. 11a's torque on a central member has no
    # reaction inside the train, so "paper" leaves Σ N P̂/ω to the housing.
    tr = tm.transmission
    central = [m for st in tr.stages for m in st.members if m not in st.planet_members]
    net = sum(res.member_torques[m] for m in central)
    # Load-independent parts with one member (open brakes, seals and support bearings against
    # the housing) react on the housing too: add their drag, which acts on the member.
    for part in (res.spin.parts() if res.spin is not None else ()):
        if len(part.members) == 1 and part.kind != "planet_bearings":
            net = net - part.torque * np.sign(part.relative_speed)
    scale = np.abs(res.input_torque) + np.abs(res.output_torque)
    if allocation == "carrier":
        np.testing.assert_array_less(np.abs(net), 1e-9 * scale)
    else:  # measured up to 2.1 N·m (gear 1, 300 N·m); zero where the driving gears are
        # planets or held, e.g. gear 1 coasting
        assert np.any(np.abs(net) > 1e-4 * scale)


def test_allocations_differ_little_on_the_8speed():
    """Both are exact in energy; they differ in the tooth forces by O(loss/power): measured
    |Δ total| ≤ 0.3 % per gear at the paper's point (README validation table)."""
    tr = load_transmission()
    a = TransmissionModel(tr, "ehl", loss_allocation="paper")
    b = TransmissionModel(tr, "ehl", loss_allocation="carrier")
    for g in (1, 2, 3, 4, 5, 7, 8, -1):
        pa = a.solve(g, 2250 * RPM, 150.0).total_loss[0]
        pb = b.solve(g, 2250 * RPM, 150.0).total_loss[0]
        assert pa != pb and abs(pb / pa - 1) < 0.005, (g, pa, pb)


# ------------------------------------------------------------------ the model on its own
def test_constant_efficiency_model_definition():
    m = get_loss_model("constant-efficiency", sun_planet_efficiency=0.98,
                       ring_planet_efficiency=0.95, bearing_drag_torque=0.2)
    assert isinstance(m, ConstantEfficiencyModel)
    tr = load_transmission()
    sp, rp = tr.stages[0].meshes
    state = MeshOperatingState(omega_a=np.array([100.0, -50.0]), omega_b=np.array([-1.0, 1.0]),
                               torque_a=np.array([10.0, 4.0]), tangential_force=np.zeros(2),
                               oil_temperature_c=np.full(2, 90.0))
    # delivered power |τ ω'| = 1000 W and 200 W: loss (1/η − 1) × delivered
    np.testing.assert_allclose(m.mesh_loss(sp, state).sliding, [1000 / 49, 200 / 49], rtol=1e-14)
    np.testing.assert_allclose(m.mesh_loss(rp, state).sliding, [1000 / 19, 200 / 19], rtol=1e-14)
    assert np.all(m.mesh_loss(rp, state).rolling == 0)
    bs = BearingOperatingState(omega_planet=np.array([-30.0]), omega_carrier=np.array([5.0]),
                               radial_load=np.array([1e3]), oil_temperature_c=np.array([90.0]))
    assert m.bearing_loss(tr.stages[0], tr.stages[0].bearing, bs).total[0] == pytest.approx(6.0)
    for bad in (dict(sun_planet_efficiency=0.0), dict(ring_planet_efficiency=1.2),
                dict(bearing_drag_torque=-1.0)):
        with pytest.raises(ValueError):
            ConstantEfficiencyModel(**bad)


def test_bearing_drag_with_carrier_allocation_energy_balance():
    tr = transmission_from_dict(simple_set(inp="s1", out="c1", brake="r1"))
    res = model(tr, "carrier", bearing_drag_torque=0.3).solve(1, 300.0, 40.0)
    assert res.bearing_loss[0] == pytest.approx(4 * 0.3 * abs(res.stages[0].planet_speed[0]))
    assert res.input_power[0] - res.output_power[0] == pytest.approx(res.total_loss[0], rel=1e-12)


def test_unknown_allocation_is_an_error():
    with pytest.raises(ValueError, match="unknown loss allocation 'ground'"):
        TransmissionModel(None, "none", loss_allocation="ground")
