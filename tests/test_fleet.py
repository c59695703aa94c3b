"""Fleet analysis: >= 10 generated bags on a Dask local cluster with 2 workers equal the serial
analysis; a broken bag is a row with its error; bag lists, globs and directories; the summary."""

import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from gearloss_ros import fleet  # dask and pyarrow: the fleet extra, part of `make setup`

REPO = Path(__file__).resolve().parents[1]
N_BAGS = 10


def _make_bags():
    if str(REPO / "bags") not in sys.path:
        sys.path.insert(0, str(REPO / "bags"))
    return importlib.import_module("make_bags")


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory):
    """10 short urban drives (seeds 1..10, ~8-12 s each) and one broken bag."""
    d = tmp_path_factory.mktemp("fleet_bags")
    mb = _make_bags()
    for i in range(N_BAGS):
        mb.generate("urban", 1 + i, d, csv_truth=False, duration=5.0, name=f"drive{i:02d}")
    broken = d / "zz_broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (broken / "zz_broken.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 64)
    return d


MODEL = {"transmission": None, "model": None, "calibration": None, "roughness_um": None,
         "loss_allocation": "carrier", "scope": None}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in fleet.TIMING_COLUMNS} for r in rows]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if isinstance(x[k], float) and math.isnan(x[k]):
                assert isinstance(y[k], float) and math.isnan(y[k]), k
            else:
                assert x[k] == y[k], (x["name"], k, x[k], y[k])


def test_dask_two_workers_equal_serial(bag_dir, tmp_path):
    bags = fleet.expand_bags([str(bag_dir)])
    assert len(bags) == N_BAGS + 1
    serial = fleet.run_fleet(bags, tmp_path / "serial", model_options=MODEL, workers=0)
    dask_rows = fleet.run_fleet(bags, tmp_path / "dask", model_options=MODEL, workers=2)
    _same(_strip(serial), _strip(dask_rows))
    table = fleet.read_table(tmp_path / "dask")
    assert [r["name"] for r in table] == [b.name for b in bags]
    ok = [r for r in table if r["ok"]]
    assert len(ok) == N_BAGS
    bad = [r for r in table if not r["ok"]]
    assert len(bad) == 1 and bad[0]["name"] == "zz_broken" and bad[0]["error"]
    for r in ok:  # the table equals each bag's own summary.json
        sm = json.loads((tmp_path / "dask" / r["output"] / "summary.json").read_text())
        assert r["energy_loss_j"] == sm["energy_loss_j"]
        assert r["duration_s"] == sm["duration_s"]
        assert r["health_verdict"] == sm["health"]["verdict"] == "OK"
        assert json.loads(r["time_per_gear_json"]) == sm["time_per_gear_s"]
        stages = sum(v for k, v in r.items() if k.startswith("energy_stage_"))
        assert stages == pytest.approx(r["energy_mesh_j"] + r["energy_bearings_j"], rel=1e-9)


def test_list_file_glob_and_cli_summary(bag_dir, tmp_path):
    lst = tmp_path / "bags.txt"
    lst.write_text("# two bags\n" + "\n".join(str(bag_dir / f"drive0{i}") for i in (0, 1)) + "\n")
    assert [b.name for b in fleet.expand_bags([str(lst)])] == ["drive00", "drive01"]
    assert len(fleet.expand_bags([str(bag_dir / "drive0*")])) == N_BAGS
    with pytest.raises(ValueError, match="no bag matches"):
        fleet.expand_bags([str(bag_dir / "nothing*")])
    out = tmp_path / "fl"
    run = subprocess.run([sys.executable, "-m", "gearloss_core.cli", "analyze", str(lst),
                          "--out", str(out), "--workers", "0", "--quiet", "--csv"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert (out / "fleet.parquet").is_file() and (out / "bags" / "drive01" / "losses.csv").is_file()
    s = subprocess.run([sys.executable, "-m", "gearloss_core.cli", "fleet", "summary", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert s.returncode == 0, s.stderr
    assert "2 bags: 2 analysed, 0 failed" in s.stdout and (out / "fleet.png").is_file()
