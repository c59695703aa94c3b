"""Validation against what Janakiraman, Kahraman & Talbot (2017) report (§3, Figs. 3–6).

Every result the paper reports (§3, Figs. 3–6) is computed with the chosen loss model and
compared with the paper's value or trend. Only the two totals at 150 N·m / 2250 rpm / 90 °C (G2 465 W, G7 129 W) may have
been used to fit the default model's global parameters (see :mod:`gearloss_core.analysis.calibration`);
everything else is a prediction and is reported as it comes out, pass or miss.

Cross-checks at the same points: ISO/TR 14179-2 mesh loss (:mod:`gearloss_core.physics.iso14179`) and
Palmgren/SKF planet-bearing loss (:mod:`gearloss_core.physics.bearing`), from the same power flow.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..chain import TransmissionModel
from ..losses.registry import DEFAULT_LOSS_MODEL
from ..evaluation.powerflow import DEFAULT_LOSS_ALLOCATION
from ..gearbox.transmission import Transmission, gear_label, load_transmission

from ..units import RPM
PAPER_POINT = dict(torque_nm=150.0, speed_rpm=2250.0, oil_c=90.0)
#: The paper models the load-dependent losses only: validation compares like with like.
PAPER_SCOPE = "load-dependent"
PAPER_TOTALS_W = {2: 465.0, 7: 129.0}  #: Fig. 4(a) / text: largest and smallest total loss
PAPER_MAX_POINT_W = {2: 2710.0, 7: 720.0}  #: at (450 N·m, 4500 rpm), Fig. 3 / text
PAPER_LOADED_COUNT = {1: 1, 2: 2, 3: 2, 4: 2, 5: 4, 7: 2, 8: 1}
GEARS = (1, 2, 3, 4, 5, 7, 8)  #: the paper's Figs. 4–6 (G6 is direct drive)


@dataclass
class Item:
    """One validation row: the paper's value or statement, ours, and whether ours agrees."""

    key: str
    description: str
    paper: str
    ours: str
    difference: str = ""
    agrees: bool | None = None  #: None: informational (no target)
    calibrated: bool = False  #: a value the default model's parameters were fitted to
    value: float | None = None  #: the main number of ``ours`` (machine-readable)


@dataclass
class ValidationReport:
    model: str
    loss_allocation: str = DEFAULT_LOSS_ALLOCATION  #: of the power flow (gearloss_core.evaluation.powerflow)
    items: list[Item] = field(default_factory=list)
    per_gear: dict = field(default_factory=dict)

    def item(self, key: str) -> Item:
        return next(i for i in self.items if i.key == key)

    def to_dict(self) -> dict:
        return {"model": self.model, "loss_allocation": self.loss_allocation, "items": [asdict(i) for i in self.items],
                "per_gear": self.per_gear}

    def table(self) -> str:
        w = max(len(i.description) for i in self.items)
        lines = [f"validation of loss model '{self.model}' (loss allocation "
                 f"'{self.loss_allocation}') against Janakiraman et al. (2017)",
                 f"{'item':<{w}}  {'paper':<24} {'ours':<30} {'difference':<14} ok"]
        for i in self.items:
            ok = {True: "yes", False: "MISS", None: "-"}[i.agrees]
            if i.calibrated:
                ok += " (fitted)"
            lines.append(f"{i.description:<{w}}  {i.paper:<24} {i.ours:<30} {i.difference:<14} "
                         f"{ok}")
        return "\n".join(lines)


def _solve_all(model: TransmissionModel, torque, speed_rpm, oil_c, gears=GEARS):
    return {g: model.solve(g, speed_rpm * RPM, torque, oil_temperature_c=oil_c) for g in gears}


def _pct(ours, paper):
    return f"{(ours / paper - 1) * 100:+.1f} %"


def cross_checks(transmission: Transmission, results: dict, oil_c: float) -> dict:
    """ISO/TR 14179-2 mesh loss and Palmgren/SKF bearing loss per gear from the same power flow.

    Returns ``{gear: {"iso_mesh_w", "iso_meshes_outside_closed_form", "palmgren_bearing_w",
    "skf_bearing_w"}}``. Lubricant: the paper's ATF. The bearing cross-checks use the planet speed relative to the carrier and the radial load of
    loaded stages only (the convention of the power flow's default).
    """
    from ..physics import bearing
    from ..physics import iso14179
    from ..gearbox.geometry import mesh_geometry
    from ..gearbox.lubricant import PAPER_ATF

    eta = float(PAPER_ATF.dynamic_viscosity(oil_c))
    nu = float(PAPER_ATF.kinematic_viscosity(oil_c))
    out = {}
    for g, res in results.items():
        iso = palm = skf = 0.0
        outside = 0  # meshes where Ohlendorf's closed-form H_V does not apply
        for st, sr in zip(transmission.stages, res.stages):
            for me in st.meshes:
                m = sr.meshes[me.kind]
                try:
                    iso += st.planets * float(iso14179.mesh_loss(
                        mesh_geometry(me), m.torque_a, m.relative_speed_a, eta,
                        me.gear_a.roughness_rq, me.gear_b.roughness_rq)[0])
                except ValueError:
                    outside += 1
            if st.bearing is not None and sr.loaded[0]:
                w = abs(float(sr.planet_speed[0]))
                fr = float(sr.bearing_radial_load_n[0])
                dm = st.bearing.pitch_diameter
                palm += st.planets * float(bearing.palmgren_total_power(fr, w, nu, dm))
                skf += st.planets * float(bearing.skf_total_power(fr, w, nu, dm))
        out[g] = {"iso_mesh_w": iso, "iso_meshes_outside_closed_form": outside,
                  "palmgren_bearing_w": palm, "skf_bearing_w": skf}
    return out


def validate(loss_model: str = DEFAULT_LOSS_MODEL, transmission: Transmission | None = None,
             **model_params) -> ValidationReport:
    """Compute every validation item with a loss model; see module docstring."""
    trans = transmission or load_transmission()
    base = TransmissionModel(trans, loss_model, scope=PAPER_SCOPE, **model_params)
    rep = ValidationReport(model=base.loss_model.name, loss_allocation=base.loss_allocation)
    T, N, C = PAPER_POINT["torque_nm"], PAPER_POINT["speed_rpm"], PAPER_POINT["oil_c"]
    r90 = _solve_all(base, T, N, C)
    r40 = _solve_all(base, T, N, 40.0)
    tot = {g: float(r.total_loss[0]) for g, r in r90.items()}
    mesh = {g: float(r.mesh_loss[0]) for g, r in r90.items()}
    bear = {g: float(r.bearing_loss[0]) for g, r in r90.items()}
    ext = {g: float(r.external_mesh_loss[0]) for g, r in r90.items()}
    inte = {g: float(r.internal_mesh_loss[0]) for g, r in r90.items()}
    add = rep.items.append

    for g in (2, 7):
        add(Item(f"total_G{g}", f"total loss G{g} (150 N·m, 2250 rpm, 90 °C)",
                 f"{PAPER_TOTALS_W[g]:.0f} W", f"{tot[g]:.1f} W", _pct(tot[g], PAPER_TOTALS_W[g]),
                 abs(tot[g] / PAPER_TOTALS_W[g] - 1) < 0.05, calibrated=True, value=tot[g]))
    others = {g: v for g, v in tot.items() if g not in (2, 7)}
    add(Item("totals_other", "total loss G1,G3,G4,G5,G8 (W)", "between G7 and G2",
             ", ".join(f"{v:.0f}" for v in others.values()), "",
             all(tot[7] < v < tot[2] for v in others.values())))
    largest = max(tot, key=lambda g: tot[g])
    smallest = min(tot, key=lambda g: tot[g])
    add(Item("ranking", "largest / smallest total (G6 excluded)", "G2 / G7",
             f"G{largest} / G{smallest}", "", largest == 2 and smallest == 7))
    add(Item("g8_below_g1", "G8 total below G1", "yes", f"G8 {tot[8]:.0f} W, G1 {tot[1]:.0f} W",
             "", tot[8] < tot[1], value=tot[8] / tot[1]))
    loaded = {g: int(sum(bool(st.loaded[0]) for st in r.stages)) for g, r in r90.items()}
    add(Item("loaded_stages", "loaded stages per gear G1..G8 (no G6)",
             " ".join(str(PAPER_LOADED_COUNT[g]) for g in GEARS),
             " ".join(str(loaded[g]) for g in GEARS), "",
             all(loaded[g] == PAPER_LOADED_COUNT[g] for g in GEARS)))
    share = {g: bear[g] / tot[g] for g in GEARS}
    add(Item("bearing_share", "bearing share of total, min–max over gears", "1/5 – 1/3",
             f"{min(share.values()):.3f} – {max(share.values()):.3f}", "",
             all(0.15 <= s <= 0.40 for s in share.values()), value=min(share.values())))
    ratio_ei = {g: ext[g] / inte[g] if inte[g] > 0 else math.inf for g in GEARS}
    low = [ratio_ei[g] for g in (1, 2, 3)]
    high = [ratio_ei[g] for g in (5, 7, 8)]
    add(Item("ext_int", "external/internal mesh loss, low (G1–3) vs high (G5,7,8)",
             "ext > int low; balanced high",
             f"{', '.join(f'{v:.2f}' for v in low)} | {', '.join(f'{v:.2f}' for v in high)}",
             "", min(low) > 1.0 and np.mean(high) < np.mean(low)))

    t40 = sum(float(r.total_loss[0]) for r in r40.values())
    m40 = sum(float(r.mesh_loss[0]) for r in r40.values())
    b40 = sum(float(r.bearing_loss[0]) for r in r40.values())
    t90, m90, b90 = sum(tot.values()), sum(mesh.values()), sum(bear.values())
    add(Item("temp_total", "40 °C / 90 °C total (sum of gears)", "≈ 1", f"{t40 / t90:.3f}",
             "", abs(t40 / t90 - 1) < 0.10, value=t40 / t90))
    add(Item("temp_mesh", "40 °C / 90 °C mesh loss", "< 1", f"{m40 / m90:.3f}", "",
             m40 < m90, value=m40 / m90))
    add(Item("temp_bearing", "40 °C / 90 °C bearing loss", "> 1", f"{b40 / b90:.3f}", "",
             b40 > b90, value=b40 / b90))

    def mesh_sum(tr):
        mdl = TransmissionModel(tr, loss_model, scope=PAPER_SCOPE, **model_params)
        return sum(float(r.mesh_loss[0]) for r in _solve_all(mdl, T, N, C).values())

    m_smooth = mesh_sum(trans.with_roughness(sun=0.1e-6, planet=0.1e-6, ring=0.1e-6))
    m_mid = mesh_sum(trans.with_roughness(sun=0.25e-6, planet=0.25e-6, ring=0.25e-6))
    m_sf_sun = mesh_sum(trans.with_roughness(sun=0.1e-6))
    m_sf_pl = mesh_sum(trans.with_roughness(planet=0.1e-6))
    add(Item("rough_all", "mesh loss, all gears Rq 0.1 / 0.5 µm", "≈ 1/3",
             f"{m_smooth / m90:.3f}", f"{(m_smooth / m90) / (1 / 3) - 1:+.0%} vs 1/3",
             abs(m_smooth / m90 - 1 / 3) < 0.08, value=m_smooth / m90))
    add(Item("rough_mid", "mesh loss, all gears Rq 0.25 / 0.5 µm", "between", f"{m_mid / m90:.3f}",
             "", m_smooth < m_mid < m90, value=m_mid / m90))
    add(Item("sf_suns", "mesh loss change, superfinished suns", "≈ −15 %",
             f"{(m_sf_sun / m90 - 1) * 100:+.1f} %", "",
             abs((m_sf_sun / m90 - 1) + 0.15) < 0.05, value=m_sf_sun / m90 - 1))
    add(Item("sf_planets", "mesh loss change, superfinished planets", "≈ −30 %",
             f"{(m_sf_pl / m90 - 1) * 100:+.1f} %", "",
             abs((m_sf_pl / m90 - 1) + 0.30) < 0.07, value=m_sf_pl / m90 - 1))

    rmax = {g: base.solve(g, 4500 * RPM, 450.0, oil_temperature_c=C) for g in (2, 7)}
    for g in (2, 7):
        v = float(rmax[g].total_loss[0])
        add(Item(f"max_G{g}", f"total loss G{g} at 450 N·m, 4500 rpm", f"{PAPER_MAX_POINT_W[g]:.0f} W",
                 f"{v:.0f} W", _pct(v, PAPER_MAX_POINT_W[g]),
                 abs(v / PAPER_MAX_POINT_W[g] - 1) < 0.10, value=v))
    # Near-linearity: exponents of a power-law fit P ∝ ω^a T^b over the paper's map range.
    speeds = np.linspace(750, 4500, 6) * RPM
    torques = np.linspace(75, 450, 6)
    exps = []
    for g in (2, 7):
        lm = base.loss_map(g, speeds, torques, C)
        W, Tq = np.meshgrid(speeds, torques, indexing="ij")
        A = np.column_stack([np.ones(W.size), np.log(W.ravel()), np.log(Tq.ravel())])
        coef, *_ = np.linalg.lstsq(A, np.log(lm.total_loss.ravel()), rcond=None)
        exps.append((g, coef[1], coef[2]))
    add(Item("linearity", "power-law exponents P ∝ ω^a T^b (G2; G7)", "nearly linear (≈1, ≈1)",
             "; ".join(f"a={a:.2f} b={b:.2f}" for _, a, b in exps), "",
             all(0.7 < a < 1.3 and 0.7 < b < 1.3 for _, a, b in exps)))
    bal = max(abs(float(r.input_power[0] - r.output_power[0] - r.total_loss[0]))
              / float(r.input_power[0]) for r in r90.values())
    add(Item("energy", "energy balance |P_in − P_out − ΣP_loss| / P_in", "0", f"{bal:.1e}", "",
             bal < 1e-9, value=bal))

    checks = cross_checks(trans, r90, C)
    for g in GEARS:
        rep.per_gear[gear_label(g)] = {
            "total_w": tot[g], "mesh_w": mesh[g], "bearing_w": bear[g],
            "external_mesh_w": ext[g], "internal_mesh_w": inte[g],
            "bearing_share": share[g], "loaded_stages": loaded[g],
            "total_40c_w": float(r40[g].total_loss[0]),
            "mesh_40c_w": float(r40[g].mesh_loss[0]),
            "bearing_40c_w": float(r40[g].bearing_loss[0]),
            "stage_w": {st.name: float(st.total_w[0]) for st in r90[g].stages},
            **checks[g]}
    for key, what, ours in (("iso_mesh", "ISO/TR 14179-2 mesh loss", mesh),
                            ("palmgren", "Palmgren bearing loss", bear),
                            ("skf", "SKF bearing loss", bear)):
        field = "iso_mesh_w" if key == "iso_mesh" else f"{key}_bearing_w"
        add(Item(key, f"{what} / ours (G1..G8)", "cross-check",
                 " ".join(f"{checks[g][field] / ours[g]:.2f}" if ours[g] > 0 else "-"
                          for g in GEARS), ""))
    return rep


def per_gear_table(rep: ValidationReport) -> str:
    keys = ("iso_mesh_w", "palmgren_bearing_w", "skf_bearing_w")
    head = (f"{'gear':>4} {'total':>7} {'mesh':>7} {'bear':>7} {'share':>6} {'ext':>7} "
            f"{'int':>7} {'tot40':>7} " + " ".join(f"{k.replace('_w', ''):>16}" for k in keys))
    lines = [head]
    for g, d in rep.per_gear.items():
        lines.append(f"{g:>4} {d['total_w']:7.1f} {d['mesh_w']:7.1f} {d['bearing_w']:7.1f} "
                     f"{d['bearing_share']:6.3f} {d['external_mesh_w']:7.1f} "
                     f"{d['internal_mesh_w']:7.1f} {d['total_40c_w']:7.1f} "
                     + " ".join(f"{d[k]:16.1f}" for k in keys))
    return "\n".join(lines)
