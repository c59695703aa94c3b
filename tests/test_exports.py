"""Loss-map exports: VECTO .vtlm (one file per gear) and MATLAB .mat.

The .vtlm check is VECTO's own rule: output torque = (input torque - torque loss) x gear ratio
must give the power flow's output torque, in driving and in coasting."""

from __future__ import annotations

import numpy as np
import pytest

from gearloss_core.chain import TransmissionModel
from gearloss_core.analysis.exports import (RPM, VTLM_HEADER, ExportError, read_vtlm, vtlm_rows,
                                   write_mat, write_vtlm)

SPEEDS = np.array([1000.0, 2500.0]) * RPM
TORQUES = np.array([-200.0, -50.0, 100.0, 300.0])


@pytest.fixture(scope="module")
def model():
    return TransmissionModel(None)


@pytest.fixture(scope="module")
def maps(model):
    return [model.loss_map(g, SPEEDS, TORQUES, oil_temperature_c=80.0) for g in (2, -1)]


def test_vtlm_follows_vectos_output_torque_rule(model, maps, tmp_path):
    for lm in maps:
        path = tmp_path / f"gear_{lm.gear}.vtlm"
        write_vtlm(path, lm, comments=["gearloss test"])
        assert path.read_text().splitlines()[1] == ",".join(VTLM_HEADER)
        rows = read_vtlm(path)
        assert rows.shape == (SPEEDS.size * TORQUES.size, 3)
        assert np.all(rows[:, 2] > 0)                               # always positive
        ratio = model.ratio(lm.gear)
        for w_rpm, t_in, t_loss in rows:
            r = model.solve(lm.gear, w_rpm * RPM, t_in, oil_temperature_c=80.0)
            assert (t_in - t_loss) * ratio == pytest.approx(float(r.output_torque[0]),
                                                            rel=1e-6, abs=1e-4)


def test_vtlm_refusals(model, maps):
    drive_only = model.loss_map(3, SPEEDS, [50.0, 100.0])
    with pytest.raises(ExportError, match="motoring"):
        vtlm_rows(drive_only)
    standstill = model.loss_map(3, [0.0, 100.0], TORQUES)
    with pytest.raises(ExportError, match="input speeds > 0"):
        vtlm_rows(standstill)
    lm = maps[0]
    broken = type(lm)(**{**lm.__dict__, "total_loss": np.where(lm.total_loss > 0, np.nan, 0)})
    with pytest.raises(ExportError, match="grid points have no loss"):
        vtlm_rows(broken)


def test_mat_round_trip(maps, tmp_path):
    from scipy.io import loadmat

    path = tmp_path / "maps.mat"
    write_mat(path, maps, oil_temperature_c=80.0, loss_model="ehl", transmission="test")
    m = loadmat(path)
    assert m["gears"].ravel().tolist() == [2, -1]
    assert [str(x[0]) if x.ndim else str(x) for x in m["gear_labels"].ravel()] == ["2", "R"]
    np.testing.assert_allclose(m["input_speed_rpm"].ravel(), [1000.0, 2500.0])
    np.testing.assert_array_equal(m["input_torque_nm"].ravel(), TORQUES)
    assert m["total_loss_w"].shape == (2, SPEEDS.size, TORQUES.size)
    for k, lm in enumerate(maps):
        np.testing.assert_array_equal(m["total_loss_w"][k], lm.total_loss)
        np.testing.assert_array_equal(m["efficiency"][k], lm.efficiency)
        np.testing.assert_allclose(m["torque_loss_nm"][k] * SPEEDS[:, None], lm.total_loss,
                                   rtol=1e-12)
    assert str(m["loss_model"][0]) == "ehl" and float(m["oil_temperature_c"][0, 0]) == 80.0
    assert str(m["units"]["total_loss_w"][0, 0][0]) == "W"


def test_map_command_formats(tmp_path):
    """gearloss map --format vtlm|mat writes the exports (files equal the library's); a grid
    without motoring points is a one-line error and leaves nothing."""
    import subprocess
    import sys

    from scipy.io import loadmat

    def run(out, *opts):
        return subprocess.run([sys.executable, "-m", "gearloss_core.cli", "map", "--out", str(out),
                               "--gears", "2,R", "--speeds-rpm", "1000,2500", "--evaluator",
                               "exact", *opts],
                              capture_output=True, text=True, timeout=300)
    proc = run(tmp_path / "v", "--format", "vtlm", "--torques-nm=-200,-50,100,300",
               "--oil-temp-c", "80")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "v").glob("*.vtlm")) == ["map_G2.vtlm", "map_GR.vtlm"]
    model = TransmissionModel(None)
    expected = vtlm_rows(model.loss_map(2, SPEEDS, TORQUES, oil_temperature_c=80.0))
    np.testing.assert_allclose(read_vtlm(tmp_path / "v" / "map_G2.vtlm"), expected, atol=1e-6)
    proc = run(tmp_path / "m", "--format", "mat", "--torques-nm=-200,-50,100,300")
    assert proc.returncode == 0, proc.stderr
    assert loadmat(tmp_path / "m" / "loss_maps.mat")["total_loss_w"].shape == (2, 2, 4)
    proc = run(tmp_path / "x", "--format", "vtlm", "--torques-nm", "100,300")
    assert proc.returncode != 0 and "motoring" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists()
