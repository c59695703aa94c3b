"""Loss tables (gearloss_core.evaluation.losstable) against the exact solver, and their cache.

Accuracy bounds (issue 9): at ≥ 2000 random points in every gear incl. reverse, drive and coast,
near-zero speed and torque (fixed seed), total loss for |T| ≥ 5 N·m max ≤ 1.5 %, p99 ≤ 0.5 %;
every component within 1.5 % of the point's total; |T| < 5 N·m max ≤ 8 % or ≤ 2 W; cycle energies
of the bundled bags within 0.5 % per component; zero speed/torque exactly zero; energy balance
≤ 1e-9 relative. The table used is the default one (default grid and domain), built once per
session (tests/conftest.py): the default configuration, i.e. allocation "carrier" and scope
"total" — the table interpolates the load-dependent components of the total-scope solve and the
open elements' drag comes from the per-gear drag tabulation and the other load-independent parts
are closed forms evaluated per point (gearloss_core.evaluation.losstable, evaluators.SpinPlan), so the
bounds hold for the total loss including drag; the drag tabulation has its own bound near the
regime boundaries (test_element_drag_table_near_the_regime_boundaries). The load-dependent scope has its own table
(test_load_dependent_scope_table).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from gearloss_core.evaluation import tablecache
from gearloss_core.chain import TransmissionModel
from gearloss_core.cli import main as cli_main
from gearloss_core.evaluation.losstable import LossTable, TableDomain, TableGrid, graded_nodes

RPM = math.pi / 30.0
ROOT = Path(__file__).resolve().parents[1]
SEED = 20261217
#: Bound of the open elements' drag tabulation against the exact model, per element and point:
#: |ΔP| ≤ max(DRAG_ABS_W, DRAG_REL · P) (measured, boundary-dense points: see
#: test_element_drag_table_near_the_regime_boundaries).
DRAG_ABS_W = 1.0
DRAG_REL = 0.01


def random_samples(rng, n, gears, domain: TableDomain):
    """Uniform over the domain, plus 5 % near standstill (1–50 rpm) and 10 % near zero torque
    (|T| < 5 N·m)."""
    g = rng.choice(gears, n)
    w = rng.uniform(domain.min_input_speed, domain.max_input_speed, n)
    near = rng.random(n) < 0.05
    w[near] = rng.uniform(domain.min_input_speed, 50 * RPM, near.sum())
    t = rng.uniform(-domain.max_coast_torque, domain.max_drive_torque, n)
    small = rng.random(n) < 0.10
    t[small] = rng.uniform(-5.0, 5.0, small.sum())
    t = np.where(np.abs(t) < domain.min_input_torque, domain.min_input_torque, t)
    c = rng.uniform(domain.min_oil_temperature_c, domain.max_oil_temperature_c, n)
    return g, w, t, c


@pytest.fixture(scope="module")
def random_comparison(table_model):
    rng = np.random.default_rng(SEED)
    gears = sorted(table_model.transmission.gears)
    g, w, t, c = random_samples(rng, 2400, gears, table_model.evaluator.table.domain)
    tab = table_model.evaluate(g, w, t, c)
    ex = table_model.exact.evaluate(g, w, t, c)
    return g, w, t, c, tab, ex


def test_random_points_answered_by_the_table(random_comparison):
    g, w, t, c, tab, ex = random_comparison
    assert (tab.evaluator == "table").all()
    assert (ex.evaluator == "exact").all() and ex.converged.all()
    assert (g < 0).sum() > 100 and (t < 0).sum() > 500 and (np.abs(t) < 5).sum() > 150
    assert (w < 50 * RPM).sum() > 80


def test_total_loss_accuracy(random_comparison):
    g, w, t, c, tab, ex = random_comparison
    tot_t, tot_e = tab.total_loss, ex.total_loss
    assert np.array_equal(tot_e == 0.0, tot_t == 0.0)  # direct drive: both exactly zero
    lossy = tot_e > 0
    rel = np.abs(tot_t - tot_e)[lossy] / tot_e[lossy]
    big = np.abs(t[lossy]) >= 5.0
    assert rel[big].max() <= 0.015, rel[big].max()
    assert np.percentile(rel[big], 99) <= 0.005, np.percentile(rel[big], 99)
    err_small = np.abs(tot_t - tot_e)[lossy][~big]
    assert np.all((rel[~big] <= 0.08) | (err_small <= 2.0)), (rel[~big].max(), err_small.max())


def test_every_component_within_1p5_percent_of_the_total(random_comparison):
    g, w, t, c, tab, ex = random_comparison
    lossy = ex.total_loss > 0
    err = np.abs(tab.components - ex.components).max(axis=1)[lossy] / ex.total_loss[lossy]
    assert err.max() <= 0.015, err.max()


def test_energy_balance_and_output_torque(random_comparison):
    g, w, t, c, tab, ex = random_comparison
    balance = tab.input_power - tab.output_power - tab.total_loss
    scale = np.maximum(tab.total_loss, 1e-12 * np.abs(tab.input_power))
    assert np.all(np.abs(balance) <= 1e-9 * np.maximum(scale, 1e-300) + 1e-9 * (scale == 0))
    # components sum to the total, and the output follows the exact one within the loss error
    np.testing.assert_allclose(tab.components.sum(axis=1), tab.total_loss, rtol=1e-15)
    np.testing.assert_allclose(tab.output_speed, ex.output_speed, rtol=1e-12)
    assert np.all(np.abs(tab.output_power - ex.output_power)
                  <= 0.015 * ex.total_loss + 2.0 + 1e-9 * np.abs(ex.input_power))


def test_indicators_and_kinematics_follow_the_exact_solver(random_comparison):
    g, w, t, c, tab, ex = random_comparison
    assert np.array_equal(tab.loaded, ex.loaded)
    np.testing.assert_allclose(tab.carrier_speed, ex.carrier_speed, rtol=1e-12, atol=1e-9)
    both = np.isfinite(ex.indicators) & np.isfinite(tab.indicators)
    assert np.array_equal(np.isfinite(ex.indicators), np.isfinite(tab.indicators))
    rel = np.abs(tab.indicators[both] / ex.indicators[both] - 1.0)
    assert np.percentile(rel, 99) < 0.05, np.percentile(rel, 99)


def test_single_point_path_equals_the_vectorised_one(random_comparison, table_model):
    g, w, t, c, tab, ex = random_comparison
    ev = table_model.evaluator
    for i in range(0, 2400, 97):
        one = ev.evaluate_point(g[i], w[i], t[i], c[i])
        assert one.evaluator == "table"
        np.testing.assert_allclose(one.components, tab.components[i], rtol=1e-6, atol=1e-12)
        assert one.output_torque == pytest.approx(tab.output_torque[i], rel=1e-6, abs=1e-9)
        np.testing.assert_array_equal(one.loaded, tab.loaded[i])
    # a batch of one (the live node's call) goes the one-point way: the same fields as the
    # vectorised batch; a small batch with an uncovered sample (10 °C oil) mixes both paths
    fields = ("components", "indicators", "output_speed", "output_torque", "loaded",
              "carrier_speed", "planet_speed", "element_slip", "valid", "converged",
              "iterations", "residual", "evaluator", "input_torque")
    for i in range(0, 2400, 211):
        one = ev.evaluate([g[i]], [w[i]], [t[i]], [c[i]])
        for f in fields:
            np.testing.assert_allclose(getattr(one, f)[0], getattr(tab, f)[i], rtol=1e-6,
                                       atol=1e-12, err_msg=f) if getattr(one, f).dtype.kind \
                == "f" else np.testing.assert_array_equal(getattr(one, f)[0],
                                                          getattr(tab, f)[i], err_msg=f)
    mixed = ev.evaluate([g[0], 3, g[1]], [w[0], 2000 * RPM, w[1]], [t[0], 150.0, t[1]],
                        [c[0], 10.0, c[1]])
    assert mixed.evaluator.tolist() == ["table", "exact", "table"]
    np.testing.assert_allclose(mixed.components[[0, 2]], tab.components[:2], rtol=1e-6,
                               atol=1e-12)
    outside = ev.evaluate_point(3, 2000 * RPM, 150.0, 10.0)
    assert outside.evaluator == "exact" and outside.total_loss > 0
    ref = table_model.solve(3, 2000 * RPM, 150.0, oil_temperature_c=10.0)
    assert outside.total_loss == pytest.approx(float(ref.total_loss[0]), rel=1e-12)
    assert outside.output_torque == pytest.approx(float(ref.output_torque[0]), rel=1e-12)
    exact_one = table_model.exact.evaluate_point(3, 2000 * RPM, 150.0, 10.0)
    np.testing.assert_array_equal(exact_one.components, outside.components)
    with pytest.raises(ValueError, match="unknown gear"):
        ev.evaluate_point(42, 100.0, 10.0, 80.0)


def test_zero_speed_and_zero_torque_are_exactly_zero(table_model):
    """Zero speed: no loss at all. Zero torque at speed: no load-dependent loss (no loaded
    contact), and in the default scope "total" the drag of the idling train as the exact solver
    gives it: the closed-form parts (planet-bearing M0 of every stage, none being loaded) to
    round-off, the open elements' drag within the drag tabulation's bound."""
    gears = sorted(table_model.transmission.gears)
    n = len(gears)
    args = (np.r_[gears, gears], np.r_[np.zeros(n), np.full(n, 300.0)],
            np.r_[np.full(n, 200.0), np.zeros(n)], 80.0)
    out = table_model.evaluate(*args)
    ex = table_model.exact.evaluate(*args)
    assert (out.evaluator == "table").all()
    assert np.all(out.load_dependent_loss == 0.0) and np.all(ex.load_dependent_loss == 0.0)
    assert np.all(out.total_loss[:n] == 0.0) and np.all(ex.total_loss[:n] == 0.0)
    assert np.all(out.load_independent_loss[n:] > 0.0)  # open elements drag at 300 rad/s
    lay = table_model.evaluator.layout
    drag = lay.spin_kind_columns("clutch_drag")
    rest = [i for i in range(len(lay.components)) if i not in drag]
    np.testing.assert_allclose(out.components[:, rest], ex.components[:, rest], rtol=1e-12,
                               atol=1e-12)
    assert np.array_equal(out.components[:, drag] == 0.0, ex.components[:, drag] == 0.0)
    err = np.abs(out.components[:, drag] - ex.components[:, drag])
    assert np.all(err <= np.maximum(DRAG_ABS_W, DRAG_REL * ex.components[:, drag])), err.max()
    # the energy balance of the table's own losses (P_in = 0 at zero torque)
    np.testing.assert_allclose(out.output_power, out.input_power - out.total_loss, rtol=1e-12,
                               atol=1e-9)


def test_load_independent_parts_equal_the_solver_and_the_shift_table(random_comparison,
                                                                     table_model):
    """Scope "total": the closed-form spin parts of a table result (bearing no-load drag, seals)
    are those of the exact solve to round-off, the open elements' drag is within the drag
    tabulation's bound, the per-element slip/drag/loss the message needs follow the
    kinematics, and the open elements of each gear are the shift table's disengaged ones."""
    g, w, t, c, tab, ex = random_comparison
    lay = table_model.evaluator.layout
    assert lay.spin_parts and table_model.scope == "total"
    drag = lay.spin_kind_columns("clutch_drag")
    closed = [i for i in range(lay.n_load_dependent, len(lay.components)) if i not in drag]
    assert drag and closed
    np.testing.assert_allclose(tab.components[:, closed], ex.components[:, closed], rtol=1e-12,
                               atol=1e-12)
    err = np.abs(tab.components[:, drag] - ex.components[:, drag])
    assert np.all(err <= np.maximum(DRAG_ABS_W, DRAG_REL * ex.components[:, drag])), err.max()
    for name in ("bearing_no_load_loss", "seal_loss"):
        np.testing.assert_allclose(getattr(tab, name), getattr(ex, name), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_allclose(tab.load_independent_loss, tab.clutch_drag_loss
                               + tab.bearing_no_load_loss + tab.seal_loss, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(tab.total_loss, tab.load_dependent_loss
                               + tab.load_independent_loss, rtol=1e-12)
    assert np.array_equal(np.isnan(tab.element_slip), np.isnan(ex.element_slip))
    np.testing.assert_allclose(tab.element_slip, ex.element_slip, rtol=1e-12, atol=1e-12)
    tr = table_model.transmission
    for i in range(0, len(g), 53):
        engaged = set(tr.gears[int(g[i])])
        expected = [e for e in lay.open_elements if e not in engaged]
        assert tab.open_elements(i) == expected
        train = table_model.train(int(g[i]))
        unit = train.unit_member_speeds()
        for k, e in enumerate(lay.open_elements):
            if e in engaged:
                continue
            members = tr.shift_elements[e].members
            slip = w[i] * (unit[members[0]] - (unit[members[1]] if len(members) > 1 else 0.0))
            assert tab.element_slip[i, k] == pytest.approx(slip, rel=1e-12, abs=1e-12)
            # drag torque × |slip| is the element's loss
            assert tab.element_drag[i, k] * abs(slip) == pytest.approx(
                tab.element_loss[i, k], rel=1e-12, abs=1e-12)
    one = table_model.evaluator.evaluate_point(g[0], w[0], t[0], c[0])
    np.testing.assert_allclose(one.components, tab.components[0], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(one.element_slip, tab.element_slip[0], rtol=1e-12)


def test_load_dependent_scope_table(table_model, tmp_path):
    """The paper's scope keeps its own table (another cache key); its accuracy in one gear with
    the default grid (2nd, drive and coast, a part of the random set's bounds)."""
    model = TransmissionModel(None, "ehl", scope="load-dependent", evaluator="table",
                              cache_dir=tmp_path)
    paper = TransmissionModel(None, "ehl", loss_allocation="paper", evaluator="table",
                              cache_dir=tmp_path)
    keys = {tablecache.table_key(m, TableDomain(), TableGrid())
            for m in (model, paper, table_model)}
    assert len(keys) == 3  # scope and allocation are in the key
    assert tablecache.is_standard(model) and tablecache.is_standard(paper)
    table = LossTable.build(model, gears=[2], processes=2)
    assert not table.layout.spin_parts and not model.exact.layout.spin_parts
    from gearloss_core.evaluation.evaluators import TableEvaluator

    ev = TableEvaluator(model.exact, table)
    rng = np.random.default_rng(SEED + 1)
    _, w, t, c = random_samples(rng, 400, [2], table.domain)
    tab = ev.evaluate(np.full(w.size, 2), w, t, c)
    ex = model.exact.evaluate(np.full(w.size, 2), w, t, c)
    assert (tab.evaluator == "table").all() and np.all(tab.load_independent_loss == 0.0)
    big = np.abs(t) >= 5.0
    rel = np.abs(tab.total_loss - ex.total_loss) / ex.total_loss
    assert rel[big].max() <= 0.015, rel[big].max()
    # the total scope's load-dependent losses differ (drag loads the meshes): a separate table
    tot = table_model.exact.evaluate(np.full(w.size, 2), w, t, c)
    assert np.max(np.abs(tot.load_dependent_loss - ex.load_dependent_loss)) > 0.0


def test_outside_the_domain_the_exact_solver_answers(table_model):
    d = table_model.evaluator.table.domain
    w = np.array([2000 * RPM, d.max_input_speed * 1.01, 2000 * RPM, 2000 * RPM, 0.5 * RPM,
                  2000 * RPM])
    t = np.array([150.0, 150.0, d.max_drive_torque + 10, 150.0, 150.0, 0.01])
    c = np.array([90.0, 90.0, 90.0, d.min_oil_temperature_c - 5, 90.0, 90.0])
    out = table_model.evaluate(np.full(6, 3), w, t, c)
    assert list(out.evaluator) == ["table", "exact", "exact", "exact", "exact", "exact"]
    ex = table_model.exact.evaluate(np.full(6, 3), w, t, c)
    np.testing.assert_array_equal(out.total_loss[1:], ex.total_loss[1:])
    invalid = table_model.evaluate([0, 99, 3], [100.0, 100.0, np.nan], [10.0, 10.0, 10.0], 80.0)
    assert list(invalid.evaluator) == ["", "", ""] and not invalid.valid.any()
    assert np.isnan(invalid.total_loss).all()


def test_overridden_parameters_use_the_exact_solver_without_building(table_model, tmp_path):
    tr = table_model.transmission.with_roughness(sun=0.25e-6)
    model = TransmissionModel(tr, "ehl", evaluator="table", cache_dir=tmp_path)
    assert not tablecache.is_standard(model)
    assert model.evaluator.table is None
    out = model.evaluate([2], [2000 * RPM], [150.0], 90.0)
    assert list(out.evaluator) == ["exact"]
    assert not list(tmp_path.iterdir())  # nothing built or written
    assert tablecache.table_key(model, TableDomain(), TableGrid()) != tablecache.table_key(
        table_model, TableDomain(), TableGrid())
    custom = TransmissionModel(None, "ehl", boundary_friction=0.08, evaluator="table",
                               cache_dir=tmp_path)
    assert not tablecache.is_standard(custom) and custom.evaluator.table is None


@pytest.fixture(scope="module")
def bag_energies(table_model):
    """Per bag: (component names, relative error of each component's cycle energy, table vs
    exact — components with less than 1 % of the cycle's loss relative to 1 % of it —, relative
    error of the cycle's total loss energy)."""
    bagio = pytest.importorskip("gearloss_ros.bagio")
    from gearloss_ros.analyze import hold_intervals, pair_inputs, prepare

    out = {}
    for name in ("urban", "highway", "wltc3b_xhigh_excerpt"):
        inp = bagio.read_inputs(ROOT / "bags" / name)
        smp = prepare(inp, "stamp", "input_shaft")
        gear, _, temp, valid, _, _ = pair_inputs(inp, smp, table_model)
        dt, _, _ = hold_intervals(smp.time_ns, smp.stamp_ok & ~smp.duplicate)
        speed, torque = inp.speed[smp.order], inp.torque[smp.order]
        tab = table_model.evaluate(gear, speed, torque, temp, valid)
        ex = table_model.exact.evaluate(gear, speed, torque, temp, valid)
        counted = tab.valid & ex.valid & ex.converged
        assert counted.sum() > 0.5 * valid.sum()
        assert (tab.evaluator[counted] == "table").mean() > 0.97, name
        e_tab = np.sum(np.where(counted[:, None], tab.components, 0.0) * dt[:, None], axis=0)
        e_ex = np.sum(np.where(counted[:, None], ex.components, 0.0) * dt[:, None], axis=0)
        total = e_ex.sum()
        scale = np.maximum(np.abs(e_ex), 0.01 * total)
        out[name] = (table_model.evaluator.layout.components, np.abs(e_tab - e_ex) / scale,
                     abs(e_tab.sum() / total - 1))
    return out


def test_bag_cycle_energies(bag_energies):
    """Cycle energies of the three bundled bags, total scope: the total loss and every
    component within 0.5 % (issue 9; measured worst: urban RS4 sun–planet sliding, −0.39 %)."""
    for name, (names, rel, total_rel) in bag_energies.items():
        assert total_rel <= 0.005, (name, total_rel)
        assert rel.max() <= 0.005, (name, names[int(np.argmax(rel))], float(rel.max()))


def test_interpolation_coordinates_reproduce_power_laws(table_model):
    """The table interpolates ln τ linearly in (√ω_I, ln |T_I|, ln η0) (module docstring): a
    loss torque τ = k e^(a √ω) |T|^b η0^c, linear in those coordinates, is reproduced at
    off-node points to float32 round-off, in both paths. An independent closed form, not the
    solver: interpolated in √|T| (the previous coordinate) it was off by up to 0.36 %."""
    from gearloss_core.evaluation.losstable import GearTable

    real = table_model.evaluator.table
    base = real.tables[(2, 1)]
    a, b, c, k = 0.05, 0.8, 0.6, 1e-3
    X, Y, Z = np.meshgrid(base.x, base.y, base.z, indexing="ij")
    ln_tau = np.log(k) + a * X + b * np.log(Y ** 2) + c * Z
    n_c, n_i = len(real.layout.components), len(real.layout.indicators)
    tab = GearTable(2, 1, base.x, base.y, base.z,
                    np.repeat(ln_tau[..., None], n_c, axis=3).astype(np.float32),
                    np.zeros(X.shape + (n_i,), np.float32), np.zeros(n_c, bool))
    synthetic = LossTable(real.layout, real.domain, real.grid, real.lubricant, {(2, 1): tab})
    rng = np.random.default_rng(SEED + 2)
    w = rng.uniform(2 * RPM, 6000 * RPM, 300)
    t = np.exp(rng.uniform(np.log(0.1), np.log(450.0), 300))
    temp = rng.uniform(25.0, 115.0, 300)
    eta = real.lubricant.dynamic_viscosity(temp)
    expected = w * k * np.exp(a * np.sqrt(w)) * t ** b * eta ** c
    comps, _ = synthetic.interpolate(2, w, t, temp)
    np.testing.assert_allclose(comps[:, 0], expected, rtol=2e-5)
    for i in range(0, 300, 37):
        one, _ = synthetic.interpolate_point(2, w[i], t[i], temp[i])
        assert one[0] == pytest.approx(expected[i], rel=2e-5)


def test_save_load_roundtrip_and_atomic_write(table_model, tmp_path):
    table = table_model.evaluator.table
    path = tmp_path / "t.npz"
    table.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]  # no temporary file left
    back = LossTable.load(path)
    assert back.layout == table.layout and back.domain == table.domain
    for key, tab in table.tables.items():
        np.testing.assert_array_equal(back.tables[key].ln_loss_torque, tab.ln_loss_torque)
    assert sorted(back.drag) == sorted(table.drag) and table.drag
    for g, d in table.drag.items():
        b = back.drag[g]
        assert (b.elements, b.speed_range, b.regime_nodes) == (d.elements, d.speed_range,
                                                                d.regime_nodes)
        for name in ("z", "bounds", "values", "zero"):
            np.testing.assert_array_equal(getattr(b, name), getattr(d, name))
    # a table of the previous format (no drag tabulation) is refused, not misread
    with np.load(path) as f:
        arrays = dict(f)
    header = json.loads(str(arrays["header"]))
    header["format"] = 1
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(ValueError, match="format 1"):
        LossTable.load(tmp_path / "old.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a table")
    with pytest.raises(ValueError, match="not a readable loss table"):
        LossTable.load(tmp_path / "bad.npz")


def test_cache_location_and_cli(table_model, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(tablecache.ENV_CACHE_DIR, raising=False)
    assert tablecache.cache_dir() == tmp_path / "xdg" / "gearloss"
    monkeypatch.setenv(tablecache.ENV_CACHE_DIR, str(tmp_path / "env"))
    assert tablecache.cache_dir() == tmp_path / "env"
    assert tablecache.cache_dir(tmp_path / "arg") == tmp_path / "arg"
    cache = str(table_model.cache_dir)
    assert cli_main(["table", "info", "--cache-dir", cache]) == 0
    text = capsys.readouterr().out
    assert "18 tables" in text and "components" in text
    assert cli_main(["table", "build", "--cache-dir", cache]) == 0
    assert "up to date" in capsys.readouterr().out
    empty = tmp_path / "empty"
    assert cli_main(["table", "info", "--cache-dir", str(empty)]) == 1
    assert "built on first use" in capsys.readouterr().out
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "losstable-0.npz").write_bytes(b"x")
    (copy / "keep.txt").write_text("user file")
    assert cli_main(["table", "clear", "--cache-dir", str(copy)]) == 0
    assert [p.name for p in copy.iterdir()] == ["keep.txt"]


def test_map_cli_uses_the_table_by_default(table_model, tmp_path, capsys):
    cache = str(table_model.cache_dir)
    argv = ["map", "--out", str(tmp_path / "t"), "--gears", "2,5", "--speeds-rpm",
            "1000:4000:4", "--torques-nm", "50:400:4", "--cache-dir", cache]
    assert cli_main(argv) == 0
    assert "evaluator table" in capsys.readouterr().out
    assert cli_main(argv[:2] + [str(tmp_path / "e")] + argv[3:] + ["--evaluator", "exact"]) == 0
    assert "evaluator exact" in capsys.readouterr().out
    tab = np.genfromtxt(tmp_path / "t" / "map_G2.csv", delimiter=",", names=True, dtype=None,
                        encoding="utf-8")
    ex = np.genfromtxt(tmp_path / "e" / "map_G2.csv", delimiter=",", names=True, dtype=None,
                       encoding="utf-8")
    assert set(tab["evaluator"]) == {"table"} and set(ex["evaluator"]) == {"exact"}
    np.testing.assert_allclose(tab["total_loss_w"], ex["total_loss_w"], rtol=0.015)


def test_graded_nodes():
    x = graded_nodes(0.1, 100.0, 10, 0.2)
    assert x[0] == pytest.approx(math.sqrt(0.1)) and x[-1] == pytest.approx(10.0)
    steps = np.diff(x)
    assert np.all(steps > 0) and steps.max() <= 1.0 + 1e-12
    assert np.all(steps[:-1] / x[:-2] <= 0.2 + 1e-9)  # geometric part: ratio ≤ 1 + grading


def test_default_domain_is_clipped_to_the_validity_limits():
    from gearloss_core.gearbox.validity import OperatingLimits

    default = TransmissionModel(None, "ehl")
    assert tablecache.default_domain(default) == TableDomain()  # 8HP70 limits contain it
    tight = TransmissionModel(None, "ehl", limits=OperatingLimits(
        max_input_speed=4000 * RPM, max_input_torque=300.0, min_oil_temperature_c=40.0,
        max_oil_temperature_c=100.0))
    d = tablecache.default_domain(tight)
    assert d.max_input_speed == pytest.approx(4000 * RPM)
    assert d.max_drive_torque == d.max_coast_torque == 300.0
    assert (d.min_oil_temperature_c, d.max_oil_temperature_c) == (40.0, 100.0)


def test_table_key_follows_the_content_not_the_path(tmp_path):
    """The same transmission file in another place (a wheel install, a copy) has the same table;
    a changed file another one."""
    import shutil

    from gearloss_core.chain import TransmissionModel
    from gearloss_core.evaluation.tablecache import DEFAULT_GRID, default_domain, table_key
    from gearloss_core.gearbox.transmission import load_transmission

    here = TransmissionModel(None, "ehl")
    copy = tmp_path / "copy.toml"
    shutil.copy(here.transmission.path, copy)
    there = TransmissionModel(load_transmission(copy), "ehl")
    assert here.transmission.path != there.transmission.path
    key = table_key(here, default_domain(here), DEFAULT_GRID)
    assert table_key(there, default_domain(there), DEFAULT_GRID) == key
    copy.write_text(copy.read_text().replace("face_width_mm = ", "face_width_mm = 1", 1))
    other = TransmissionModel(load_transmission(copy), "ehl")
    assert table_key(other, default_domain(other), DEFAULT_GRID) != key


def _exact_regime_boundaries(spin_model, drag, unit_1, unit_2, temps):
    """Input speeds (rad/s) at which an open element's gap stops being full and runs dry, at
    each temperature: bisection (60 halvings of ln ω) on the regime of the exact model
    (SpinLossModel.clutch_drag, wetted radius r_o, between, r_i), independent of the table."""
    out = []
    for regime in (1, 2):
        lo = np.full(temps.size, math.log(1.0 * RPM))
        hi = np.full(temps.size, math.log(7000.0 * RPM))
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            w = np.exp(mid)
            _, r_e, _ = spin_model.clutch_drag(drag, w * unit_1, w * unit_2, temps)
            reached = (r_e < drag.outer_radius) if regime == 1 else (r_e <= drag.inner_radius)
            hi, lo = np.where(reached, mid, hi), np.where(reached, lo, mid)
        out.append(np.exp(hi))
    return out


def test_element_drag_table_near_the_regime_boundaries(table_model):
    """The open elements' drag tabulation (losstable.ElementDragTable) against the exact model
    (SpinLossModel, the film-temperature solve) at points dense around the kinks: for every
    gear and open element, at 6 random oil temperatures, the two regime boundary speeds found
    here by bisection on the exact model, and points at ±0.01 %, ±0.1 %, ±1 % and ±5 % of
    them, plus 100 random points per gear. Bound per element and point: |ΔP| ≤ 1 W or ≤ 1 % of
    P (DRAG_ABS_W, DRAG_REL); measured worst 0.53 W and 0.62 % above 1 W (3528 points; at
    random points of all gears, 0.76 W at 1.9 kW, reverse, 920 rpm, 21 °C). A grid that ignored the kinks misses them by up to 13× a point's total
    (losstable module docstring)."""
    ev, tr = table_model.evaluator, table_model.transmission
    spin_model = table_model.spin_loss_model
    lay = ev.layout
    rng = np.random.default_rng(SEED + 5)
    d = ev.table.domain
    worst_abs, worst_rel, checked = 0.0, 0.0, 0
    for gear in sorted(tr.gears):
        unit = table_model.train(gear).unit_member_speeds()
        engaged = set(tr.gears[gear])
        for name in lay.open_elements:
            if name in engaged:
                continue
            el = tr.shift_elements[name]
            u1 = unit[el.members[0]]
            u2 = unit[el.members[1]] if len(el.members) > 1 else 0.0
            temps = rng.uniform(d.min_oil_temperature_c, d.max_oil_temperature_c, 6)
            speeds, temp_of = [], []
            for edge in _exact_regime_boundaries(spin_model, el.drag, u1, u2, temps):
                for f in (1e-4, 1e-3, 1e-2, 5e-2):
                    for sgn in (-1.0, 1.0):
                        speeds.append(edge * (1.0 + sgn * f))
                        temp_of.append(temps)
            w = np.concatenate(speeds + [rng.uniform(d.min_input_speed, d.max_input_speed,
                                                     100)])
            c = np.concatenate(temp_of + [rng.uniform(d.min_oil_temperature_c,
                                                      d.max_oil_temperature_c, 100)])
            keep = (w >= d.min_input_speed) & (w <= d.max_input_speed)
            w, c = w[keep], c[keep]
            torque, _, _ = spin_model.clutch_drag(el.drag, w * u1, w * u2, c)
            exact = torque * np.abs(w * (u1 - u2))
            out = ev.evaluate(np.full(w.size, gear), w, np.full(w.size, 100.0), c)
            assert (out.evaluator == "table").all()
            got = out.component(f"spin.elements.{name}")
            err = np.abs(got - exact)
            assert np.all(err <= np.maximum(DRAG_ABS_W, DRAG_REL * exact)), (
                gear, name, float(err.max()), float(w[np.argmax(err)] / RPM))
            big = exact > 1.0
            worst_abs = max(worst_abs, float(err.max()))
            worst_rel = max(worst_rel, float((err[big] / exact[big]).max(initial=0.0)))
            checked += w.size
            # the one-point path: the same numbers
            for i in range(0, w.size, 17):
                one = ev.evaluate_point(gear, w[i], 100.0, c[i])
                assert one.components[lay.index(f"spin.elements.{name}")] == pytest.approx(
                    got[i], rel=1e-12, abs=1e-12)
    assert checked > 2000
    print(f"drag tabulation near the kinks: {checked} points, worst {worst_abs:.3f} W, "
          f"{worst_rel:.2%} above 1 W")


def test_closed_form_spin_parts_on_both_sides_of_palmgrens_speed_limit(table_model):
    """SpinPlan's Palmgren M0 (planet bearings of unloaded stages; at zero torque every stage)
    equals the exact model's (SpinLossModel → bearing.palmgren_torques) on both branches of
    Palmgren's law, ν n ≥ 2000 and below (M0 = 160e-7 f0 d_m³), including the step between."""
    ev = table_model.evaluator
    lay = ev.layout
    lub = table_model.spin_loss_model.lubricant
    cols = [i for i, (grp, _) in enumerate(lay.spin_parts) if grp != "elements"]
    w = np.geomspace(1.0 * RPM, 7000.0 * RPM, 400)
    for temp in (20.0, 120.0):
        for gear in (1, 5, -1):
            plan = ev.spin_plan(gear, 0)
            assert plan is not None and plan.bearings
            nu = float(lub.kinematic_viscosity(temp)) * 1e6
            x = np.array([nu * c * w / RPM for _, c, _, _, _ in plan.bearings])
            got, _ = plan.evaluate(w, np.full(w.size, nu),
                                   np.full(w.size, math.log(float(lub.dynamic_viscosity(temp)))))
            exact, _ = table_model.exact.spin_columns(gear, w, np.zeros(w.size),
                                                      np.full(w.size, temp))
            np.testing.assert_allclose(got[:, cols], exact[:, cols], rtol=1e-12, atol=0.0)
            if temp == 120.0:
                assert (x < 2000.0).any() and (x >= 2000.0).any()


def test_drag_table_refuses_regimes_out_of_order(table_model):
    """The drag tabulation assumes the gap gets drier with speed (full, partly wetted, dry);
    a model whose regimes do not follow each other so (here: the wetted radius reported
    alternately full and dry along the speed) gets no drag table for the gear (the table
    evaluator then evaluates it exactly), instead of a table with kinks inside its cells."""
    from types import SimpleNamespace

    from gearloss_core.evaluation.losstable import ElementDragTable

    real = table_model.exact

    class Alternating:
        def __init__(self, train):
            self.train = train

        def spin_losses(self, *args, **kw):
            spin = self.train.spin_losses(*args, **kw)
            for name, part in spin.elements.items():
                d = table_model.transmission.shift_elements[name].drag
                flip = np.arange(part.wetted_radius.size) % 2 == 1
                part.wetted_radius = np.where(flip, d.inner_radius, d.outer_radius)
            return spin

    fake = SimpleNamespace(transmission=table_model.transmission,
                           spin_loss_model=table_model.spin_loss_model,
                           loss_model=table_model.loss_model, unloaded_stage_bearing_loss=False,
                           exact=SimpleNamespace(train=lambda g: Alternating(real.train(g))))
    domain = table_model.evaluator.table.domain
    assert ElementDragTable.build(table_model, 4, domain, TableGrid()) is not None
    assert ElementDragTable.build(fake, 4, domain, TableGrid()) is None


def test_progress_bar_ends_its_line():
    """A finished bar ends its line once; a bar stopped early (an interrupted build) is ended by
    end(), so that the next message starts on its own line; end() adds nothing otherwise."""
    import io

    from gearloss_core.evaluation.losstable import ProgressBar

    done = io.StringIO()
    bar = ProgressBar("table", done)
    for k in range(1, 4):
        bar(k, 3)
    bar.end()
    text = done.getvalue()
    assert text.count("\n") == 1 and text.endswith(" s\n") and " 3/3 " in text.split("\r")[-1]
    stopped = io.StringIO()
    bar = ProgressBar("table", stopped)
    bar(1, 18)
    assert "\n" not in stopped.getvalue()
    bar.end()
    bar.end()
    text = stopped.getvalue()
    assert text.count("\n") == 1 and text.endswith(" s\n") and " 1/18 " in text
