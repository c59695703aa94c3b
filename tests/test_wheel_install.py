"""A wheel of the repository, installed into a fresh venv with only the ``bags`` extra (no ROS),
runs ``gearloss analyze`` on a bundled bag: the wheel carries the interface definitions the
analyzer needs (``share/gearloss_msgs``) and everything else it reads.
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile

import pytest

from ros_helpers import REPO_ROOT

BAG = REPO_ROOT / "bags" / "urban"


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH", "PYTHONPATH",
                        "AMENT_PREFIX_PATH", "VIRTUAL_ENV")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(argv, **kw):
    proc = subprocess.run([str(a) for a in argv], capture_output=True, text=True,
                          env=_clean_env(), stdin=subprocess.DEVNULL, **kw)
    assert proc.returncode == 0, f"{argv}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", out, REPO_ROOT],
         timeout=300)
    (whl,) = out.glob("gearloss-*.whl")
    return whl


def test_wheel_contents(wheel):
    import gearloss_core

    names = zipfile.ZipFile(wheel).namelist()
    version = gearloss_core.__version__
    assert wheel.name.startswith(f"gearloss-{version}-")
    for msg in (REPO_ROOT / "msg_defs" / "msg").glob("*.msg"):
        assert f"gearloss-{version}.data/data/share/gearloss_msgs/msg/{msg.name}" in names
    assert "gearloss_core/py.typed" in names and "gearloss_ros/py.typed" in names
    assert f"gearloss-{version}.dist-info/licenses/LICENSE" in names
    meta = zipfile.ZipFile(wheel).read(f"gearloss-{version}.dist-info/METADATA").decode()
    assert "License-Expression: Apache-2.0" in meta


def test_fresh_venv_analyzes_a_bundled_bag(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    _run([py, "-m", "pip", "install", "-q", f"{wheel}[bags]"], timeout=600, cwd=tmp_path)
    # no ROS in there, and the checkout is not what gets imported
    probe = _run([py, "-c", "import importlib.util as u, gearloss_ros; "
                  "print(u.find_spec('rclpy') is None, gearloss_ros.__file__)"], cwd=tmp_path)
    no_rclpy, location = probe.stdout.split()
    assert no_rclpy == "True" and location.startswith(str(env_dir)), probe.stdout
    out = tmp_path / "out"
    _run([env_dir / "bin" / "gearloss", "analyze", BAG, "--out", out, "--duration", "10",
          "--no-plot", "--quiet", "--csv"], timeout=600, cwd=tmp_path)
    assert (out / "losses").is_dir() and (out / "summary.json").is_file()
    # the same analysis from the checkout (this venv) gives the same numbers
    ref = tmp_path / "ref"
    _run([sys.executable, "-m", "gearloss_core.cli", "analyze", BAG, "--out", ref,
          "--duration", "10", "--no-plot", "--quiet", "--csv"], timeout=600, cwd=REPO_ROOT)
    got, want = _rows(out / "losses.csv"), _rows(ref / "losses.csv")
    assert len(got) == len(want) > 500
    assert got[0].keys() == want[0].keys()
    valid = 0
    for g, w in zip(got, want):
        for key, value in w.items():
            try:
                a, b = float(g[key]), float(value)
            except ValueError:
                assert g[key] == value, key
                continue
            assert a == pytest.approx(b, rel=1e-9, abs=1e-12, nan_ok=True), key
        valid += w.get("valid") in ("1", "True", "true")
    assert valid > 0


def _rows(path):
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
