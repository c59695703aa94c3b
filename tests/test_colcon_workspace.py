"""Both ROS 2 packages built by colcon in a workspace, and the installed executable answering over
DDS.

``scripts/colcon_build.sh`` builds ``gearloss_msgs`` (``msg_defs/``, ament_cmake) and
``gearloss_ros`` (``ros_pkg/``, ament_python) against the venv's ROS 2 Jazzy wheels into a
temporary workspace. The node is then started the way ``ros2 run gearloss_ros gearloss_monitor``
starts it on a full install (ros2cli is not among the wheels): the workspace's ``setup.sh`` is
sourced, the package prefix is looked up in the ament index and ``lib/gearloss_ros/<executable>``
is executed. Its losses must equal the core's.
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    DOMAIN_ID, REPO_ROOT, VENV_PYTHON, kill_quietly, ros_child_env, ros_env, start_command,
    stop_process, wait_for_output,
)

PACKAGE = "gearloss_ros"
EXECUTABLES = ("gearloss_monitor", "gearloss_monitor_lifecycle", "gearloss_replay",
               "gearloss_can", "gearloss")

#: ``ros2 run PACKAGE EXECUTABLE ARGS...`` as ros2run implements it: ament index -> lib/PACKAGE
ROS2_RUN = ("import os, sys\n"
            "from ament_index_python.packages import get_package_prefix\n"
            "package, executable = sys.argv[1:3]\n"
            "path = os.path.join(get_package_prefix(package), 'lib', package, executable)\n"
            "os.execv(path, [path, *sys.argv[3:]])\n")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    if not (Path(sys.prefix) / "bin" / "colcon").exists():
        pytest.fail("colcon is not installed in the venv (make setup installs it)")
    ws = tmp_path_factory.mktemp("colcon_ws")
    proc = subprocess.run(["bash", str(REPO_ROOT / "scripts" / "colcon_build.sh"), sys.prefix,
                           str(ws)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, f"colcon build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return ws


def sourced(ws: Path, argv: list[str]) -> list[str]:
    """``argv`` run in a shell that sourced the workspace's install/setup.sh."""
    return ["sh", "-c", '. "$0/install/setup.sh" && exec "$@"', str(ws), *argv]


def run_sourced(ws: Path, argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(sourced(ws, argv), env=ros_child_env(), capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL, cwd=ws)


def test_colcon_finds_both_packages(workspace):
    out = subprocess.run([str(Path(sys.prefix) / "bin" / "colcon"), "list"], cwd=workspace,
                         capture_output=True, text=True, timeout=60,
                         env=ros_child_env()).stdout
    found = {line.split()[0]: line.split()[-1] for line in out.splitlines() if line.strip()}
    assert found == {"gearloss_msgs": "(ros.ament_cmake)", "gearloss_ros": "(ros.ament_python)"}, out


def test_install_layout(workspace):
    prefix = workspace / "install" / PACKAGE
    share = prefix / "share" / PACKAGE
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    manifest = ET.parse(share / "package.xml").getroot()
    assert manifest.findtext("name") == PACKAGE
    assert manifest.find("export/build_type").text == "ament_python"
    # every exec_depend is a real ROS package name or rosdep key the code needs
    deps = {e.text for e in manifest.findall("exec_depend")}
    assert {"rclpy", "lifecycle_msgs", "sensor_msgs", "std_msgs", "diagnostic_msgs",
            "gearloss_msgs", "launch_ros"} <= deps
    assert (share / "launch" / "monitor.launch.py").is_file()
    assert (share / "config" / "monitor.yaml").is_file()
    for exe in EXECUTABLES:
        path = prefix / "lib" / PACKAGE / exe
        assert path.is_file() and os.access(path, os.X_OK), path


def test_ament_index_resolves_the_installed_packages(workspace):
    code = ("import gearloss_ros, gearloss_core, gearloss_msgs\n"
            "from ament_index_python.packages import get_package_share_directory as share\n"
            "print(share('gearloss_ros')); print(share('gearloss_msgs'))\n"
            "print(gearloss_ros.__file__); print(gearloss_core.__file__);"
            " print(gearloss_msgs.__file__)\n")
    proc = run_sourced(workspace, [VENV_PYTHON, "-c", code])
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split()
    install = str(workspace / "install")
    assert lines[0] == f"{install}/gearloss_ros/share/gearloss_ros"
    assert lines[1] == f"{install}/gearloss_msgs/share/gearloss_msgs"
    # the Python code comes from the install space, not from the checkout or the venv
    for path in lines[2:]:
        assert path.startswith(install + "/"), path


def test_installed_help_without_ros(workspace):
    proc = run_sourced(workspace, [VENV_PYTHON, "-c", ROS2_RUN, PACKAGE, "gearloss_monitor",
                                   "--help"])
    assert proc.returncode == 0, proc.stderr
    assert "usage: gearloss_monitor" in proc.stdout or "usage: gearloss-monitor" in proc.stdout


def test_installed_executable_answers_over_dds(workspace, ros_env):
    import rclpy
    from rclpy.context import Context

    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL
    from test_monitor_node import Client, assert_fields_equal, expected_fields, msg_to_dict

    ns = "/colcon_ws"
    argv = [VENV_PYTHON, "-c", ROS2_RUN, PACKAGE, "gearloss_monitor", "--ros-args",
            "-r", f"__ns:={ns}", "-p", "gear_timeout_s:=5.0",
            "-p", "evaluator:=exact"]   # compared with TransmissionModel.solve
    proc = start_command(sourced(workspace, argv), cwd=workspace)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    client = None
    try:
        wait_for_output(proc, "publishing", timeout=60)
        client = Client(ctx, ns=ns)
        client.wait_connected(timeout=30)
        core = TransmissionModel(None, DEFAULT_LOSS_MODEL)
        client.set_state(gear=4, temp=85.0)
        out = client.sample(260.0, 140.0)
        assert out.valid, out.status
        assert_fields_equal(msg_to_dict(out), expected_fields(core, 4, 260.0, 140.0, 85.0))
        reply = client.call_map([2], [150.0, 300.0], [100.0])
        assert reply.success, reply.message
        assert len(reply.maps) == 1 and len(reply.maps[0].total_loss) == 2
    finally:
        if client is not None:
            client.close()
        ctx.try_shutdown()
        if proc.poll() is None:
            stop_process(proc)
        else:
            kill_quietly(proc)


def test_launch_file_names_installed_things(workspace):
    """``launch``/``launch_ros`` are not among the wheels: check statically that every node the
    launch file starts is an installed executable of an installed package, with the installed
    parameter file."""
    import ast

    share = workspace / "install" / PACKAGE / "share" / PACKAGE
    tree = ast.parse((share / "launch" / "monitor.launch.py").read_text())
    constants = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
                 for t in n.targets if isinstance(t, ast.Name) and isinstance(n.value, ast.Constant)}
    started = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") in ("Node", "LifecycleNode"):
            kw = {k.arg: k.value for k in call.keywords}
            package = kw["package"]
            package = constants[package.id] if isinstance(package, ast.Name) else package.value
            started.append((package, kw["executable"].value))
    assert {e for _, e in started} == {"gearloss_monitor", "gearloss_monitor_lifecycle"}
    for package, exe in started:
        assert (workspace / "install" / package / "lib" / package / exe).is_file(), (package, exe)
    # the default parameters file: share/<package>/config/monitor.yaml
    src = ast.unparse(tree)
    assert "get_package_share_directory(PACKAGE), 'config', 'monitor.yaml'" in src
    assert (share / "config" / "monitor.yaml").is_file()
    # the parameters file is not overridden behind the user's back: only use_sim_time is
    overrides = next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                     and getattr(n.targets[0], "id", "") == "overrides")
    assert [k.value for k in overrides.keys] == ["use_sim_time"]
