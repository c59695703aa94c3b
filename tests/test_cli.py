"""The ``gearloss`` command line, run as a user would (a real subprocess)."""

import json
import subprocess
import sys

import pytest

GEARLOSS = [sys.executable, "-m", "gearloss_core.cli"]


def run(*args, check=True):
    proc = subprocess.run(GEARLOSS + list(args), capture_output=True, text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_solve_json_schema_and_balance():
    out = json.loads(run("solve", "--gear", "2", "--speed-rpm", "2250", "--torque-nm", "150",
                         "--json").stdout)
    for key in ("gear", "ratio", "input", "output", "total_loss_w", "efficiency", "iterations",
                "converged", "stages"):
        assert key in out
    assert out["gear"] == "2" and out["ratio"] == pytest.approx(3.1304, abs=1e-4)
    for side in ("input", "output"):
        assert set(out[side]) >= {"speed_rad_s", "torque_nm", "power_w"}
    assert len(out["stages"]) == 4
    for st in out["stages"]:
        assert set(st) >= {"name", "loaded", "sun_planet", "ring_planet", "bearings_w", "total_w"}
        for mesh in ("sun_planet", "ring_planet"):
            assert set(st[mesh]) >= {"sliding_w", "rolling_w", "total_w"}
    assert out["input"]["power_w"] - out["output"]["power_w"] == pytest.approx(
        out["total_loss_w"], rel=1e-9, abs=1e-6)
    assert out["converged"] is True


def test_solve_reverse_and_output_torque():
    rev = json.loads(run("solve", "--gear", "R", "--speed-rpm", "1000", "--torque-nm", "100",
                         "--model", "none", "--json").stdout)
    assert rev["ratio"] == pytest.approx(-3.2968, abs=1e-4)
    assert rev["output"]["speed_rad_s"] < 0 and rev["output"]["power_w"] > 0
    out = json.loads(run("solve", "--gear", "-1", "--speed-rpm", "1000", "--output-torque-nm",
                         str(rev["output"]["torque_nm"]), "--model", "none", "--json").stdout)
    assert out["input"]["torque_nm"] == pytest.approx(100.0, rel=1e-9)


def test_errors_are_messages_not_tracebacks(tmp_path):
    proc = run("solve", "--gear", "9", "--speed-rpm", "1000", "--torque-nm", "100", check=False)
    assert proc.returncode == 2 and "unknown gear 9" in proc.stderr
    assert "Traceback" not in proc.stderr
    bad = tmp_path / "t.toml"
    bad.write_text("name = 'x'\n")
    proc = run("solve", "--gear", "1", "--speed-rpm", "1", "--torque-nm", "1",
               "--transmission", str(bad), check=False)
    assert proc.returncode == 2 and "no [[stages]] defined" in proc.stderr
    proc = run("solve", "--gear", "1", "--speed-rpm", "1", "--torque-nm", "1", "--model", "magic",
               check=False)
    assert proc.returncode == 2 and "unknown loss model 'magic'" in proc.stderr


def test_demo_prints_every_gear():
    text = run("demo").stdout
    for label in ("1", "2", "5", "8", "R"):
        assert any(line.split()[:1] == [label] for line in text.splitlines())
    assert "direct drive" in text


def test_validate_command_json():
    out = json.loads(run("validate", "--json").stdout)
    items = {i["key"]: i for i in out["items"]}
    assert items["ranking"]["agrees"] is True and items["energy"]["agrees"] is True
    assert items["total_G2"]["calibrated"] is True
    assert set(out["per_gear"]) == {"1", "2", "3", "4", "5", "7", "8"}


def test_core_never_imports_ros_or_bag_libraries():
    code = ("import sys, gearloss_core, gearloss_core.chain, gearloss_core.losses.models, "
            "gearloss_core.analysis.validation, gearloss_core.cli; gearloss_core.cli._load_extra_commands; "
            "bad = [m for m in ('rclpy', 'rosbags', 'mcap', 'gearloss_ros') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_loss_allocation_option_and_constant_efficiency_model():
    args = ("solve", "--gear", "2", "--speed-rpm", "2250", "--torque-nm", "150", "--model",
            "constant-efficiency", "--json")
    carrier = json.loads(run(*args).stdout)
    paper = json.loads(run(*args, "--loss-allocation", "paper").stdout)
    assert (carrier["loss_allocation"], paper["loss_allocation"]) == ("carrier", "paper")
    assert carrier["loss_model"] == "constant-efficiency"
    for out in (carrier, paper):
        assert out["bearing_loss_w"] == 0.0 and out["mesh_loss_w"] > 0
        assert out["input"]["power_w"] - out["output"]["power_w"] == pytest.approx(
            out["total_loss_w"], rel=1e-9)
    assert carrier["total_loss_w"] != paper["total_loss_w"]
    proc = run(*args, "--loss-allocation", "ground", check=False)
    assert proc.returncode == 2 and "invalid choice: 'ground'" in proc.stderr
