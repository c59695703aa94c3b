"""Shared helpers for the ROS 2 integration tests (real rclpy, real DDS, separate processes).

Use from a test module::

    from ros_helpers import ros_env, rclpy_node, start_python, start_node, stop_process, spin_until
    from ros_helpers import wait_for_output, wait_for_future, kill_quietly, ros_child_env, DOMAIN_ID

(``tests/`` is on ``sys.path`` under pytest's default rootdir-based import mode; importing the
fixtures ``ros_env`` and ``rclpy_node`` into the test module is enough to make pytest use them.)

Isolation
---------
Every test session gets its own DDS domain: ``ROS_DOMAIN_ID`` = 1 + pid % 101 (1..101, the range
that is safe on Linux without clashing with ephemeral ports; override with
``GEARLOSS_TEST_DOMAIN_ID``), and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so nothing leaves the
machine. ``ROS_STATIC_PEERS`` and the deprecated ``ROS_LOCALHOST_ONLY`` are removed. The settings
are applied to the test process itself (before ``rclpy.init``) and to every child started with
:func:`ros_child_env`.

The wheels' bootstrapper (``ros_wheels_bootstrapper.pth``)
---------------------------------------------------------
The ROS 2 wheels install ``ros_wheels_bootstrapper.pth`` into the venv's site-packages. It runs at
interpreter start (``site`` processes ``.pth`` files, so every ``python``, ``python -m pytest``,
``python -m pip`` of that venv, but not ``python -S``) and does exactly this:

* if the environment variable ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` is set to a non-empty string it
  does nothing (an empty string counts as unset);
* otherwise it builds a new ``LD_LIBRARY_PATH`` from ``{sys.prefix}/lib``, every
  ``site-packages/ros_*.libs`` directory of that venv and the entries already in
  ``LD_LIBRARY_PATH``, sets ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` and ``os.execve``-s
  ``sys.executable`` with ``sys.orig_argv``. Same pid (so SIGINT to a Popen'd child still reaches
  it), same arguments, one extra interpreter start (~20 ms).

Consequences:

* The guard alone is not enough: with ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` but without the venv's
  library directories in ``LD_LIBRARY_PATH``, ``import rclpy`` fails with
  ``ImportError: librcl_action.so: cannot open shared object file``. A child inheriting the guard
  from a process of *another* environment (another venv, a sourced full ROS install, a tool
  launched from inside a venv python) therefore skips its own bootstrap and breaks. This module's
  :func:`ros_child_env` removes the guard and the parent's bootstrap-added library directories,
  so each child bootstraps itself against its own venv.
* The new ``LD_LIBRARY_PATH`` is assembled through a ``set``: its order (including the order of
  entries the user had before) changes from run to run with the string-hash seed. If two
  directories provide the same library (e.g. a sourced ``/opt/ros/jazzy/lib`` plus the venv),
  which one wins is random. Do not mix a sourced ROS install with the venv.
* Code that inspects ``os.environ`` in a venv python always sees the *re-executed* environment
  (guard ``1`` and the long ``LD_LIBRARY_PATH``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]

#: the interpreter of the venv the tests run in (``make test`` runs ``.venv/bin/python -m pytest``)
VENV_PYTHON = sys.executable

from gearloss_ros.child_env import BOOTSTRAP_GUARD, _REMOVED_ROS_VARS  # noqa: E402,F401
from gearloss_ros.child_env import bootstrap_lib_dirs as _bootstrap_lib_dirs  # noqa: E402,F401
from gearloss_ros import child_env as _child_env  # noqa: E402

# A shell runs background jobs (`make test &` in a script) with SIGINT ignored, and an ignored
# signal stays ignored across fork/exec: the children would then never see the SIGINT that
# stop_process() sends (Python does not install its KeyboardInterrupt handler when SIGINT is
# ignored at start). A handled signal is reset to the default on exec, so handle it here.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    except ValueError:  # not the main thread
        pass


def session_domain_id() -> int:
    """DDS domain id of this test session: 1 + pid % 101, or ``GEARLOSS_TEST_DOMAIN_ID``."""
    override = os.environ.get("GEARLOSS_TEST_DOMAIN_ID")
    if override:
        value = int(override)
        if not 0 <= value <= 232:
            raise ValueError(f"GEARLOSS_TEST_DOMAIN_ID={value} is outside 0..232")
        return value
    return 1 + os.getpid() % 101


DOMAIN_ID = session_domain_id()


def ros_settings() -> dict[str, str]:
    """The ROS isolation variables of this session."""
    return _child_env.ros_settings(DOMAIN_ID)


def ros_child_env(extra: Mapping[str, str] | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a child process of this session (:func:`gearloss_ros.child_env.ros_child_env`
    with the session's domain id)."""
    return _child_env.ros_child_env(DOMAIN_ID, extra, base)


@pytest.fixture(scope="session")
def ros_env(table_model, table_cache_dir) -> dict[str, str]:
    """Session fixture: applies the ROS isolation variables to this process; returns the child env.

    Must be requested before ``rclpy.init`` runs (the :func:`rclpy_node` fixture depends on it).
    It depends on ``table_model`` (tests/conftest.py): the loss table of the node's default
    configuration is in the session's cache before any node starts, and every child finds it
    there (``GEARLOSS_CACHE_DIR``), so that no node process builds a table.
    """
    from gearloss_core.evaluation.tablecache import ENV_CACHE_DIR

    mp = pytest.MonkeyPatch()
    for name in _REMOVED_ROS_VARS:
        mp.delenv(name, raising=False)
    for name, value in ros_settings().items():
        mp.setenv(name, value)
    mp.setenv(ENV_CACHE_DIR, str(table_cache_dir))
    try:
        yield ros_child_env()
    finally:
        mp.undo()


# ---------------------------------------------------------------------------------------------
# child processes


class RosProcess(subprocess.Popen):
    """A ``Popen`` whose combined stdout/stderr goes to a temporary file (no pipe to fill up)."""

    log_file: "tempfile._TemporaryFileWrapper[bytes]"
    description: str

    def output(self) -> str:
        """Everything the child wrote so far (stdout and stderr interleaved)."""
        self.log_file.flush()
        with open(self.log_file.name, "rb") as fh:
            return fh.read().decode("utf-8", "replace")


def start_python(argv: Sequence[str], *, env: Mapping[str, str] | None = None,
                 python: str | os.PathLike | None = None, cwd: str | os.PathLike | None = None) -> RosProcess:
    """Start ``python *argv`` (e.g. ``["-c", code]`` or ``["-m", module, ...]``) as a child.

    ``env`` defaults to :func:`ros_child_env`; ``python`` to the venv's interpreter.
    """
    return start_command([os.fspath(python or VENV_PYTHON), *argv], env=env, cwd=cwd)


def start_command(cmd: Sequence[str], *, env: Mapping[str, str] | None = None,
                  cwd: str | os.PathLike | None = None) -> RosProcess:
    """Start any command as a child (output to a temporary file); ``env`` defaults to
    :func:`ros_child_env`."""
    log_file = tempfile.NamedTemporaryFile(prefix="gearloss-child-", suffix=".log", delete=False)
    cmd = [os.fspath(c) for c in cmd]
    proc = RosProcess(cmd, env=dict(env) if env is not None else ros_child_env(),
                      cwd=os.fspath(cwd or REPO_ROOT), stdin=subprocess.DEVNULL,
                      stdout=log_file, stderr=subprocess.STDOUT)
    proc.log_file = log_file
    proc.description = " ".join(cmd)[:200]
    return proc


def start_node(module: str, *, ros_args: Iterable[str] = (), args: Iterable[str] = (),
               env: Mapping[str, str] | None = None, python: str | os.PathLike | None = None,
               cwd: str | os.PathLike | None = None) -> RosProcess:
    """Start ``python -m module *args --ros-args *ros_args`` (e.g. ``-p name:=value``, ``-r a:=b``)."""
    argv = ["-m", module, *args]
    ros_args = list(ros_args)
    if ros_args:
        argv += ["--ros-args", *ros_args]
    return start_python(argv, env=env, python=python, cwd=cwd)


def stop_process(proc: RosProcess, *, timeout: float = 10.0, ok_returncodes: Iterable[int] = (0,),
                 check: bool = True) -> str:
    """Send SIGINT, wait up to ``timeout`` s, return the child's output.

    With ``check`` (default) raise ``AssertionError`` (with the output) if the child had already
    died, does not exit in time (it is then killed) or exits with a code not in ``ok_returncodes``.
    A well-behaved rclpy program catches ``KeyboardInterrupt``/``ExternalShutdownException``
    around its spin, cleans up and returns 0.
    """
    already_dead = proc.poll() is not None
    hung = False
    if not already_dead:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            hung = True
            proc.kill()
            proc.wait(timeout=5)
    out = proc.output()
    proc.log_file.close()
    try:
        os.unlink(proc.log_file.name)
    except OSError:
        pass
    if check:
        where = f"child `{proc.description}`"
        if already_dead:
            raise AssertionError(f"{where} had exited (code {proc.returncode}) before SIGINT; output:\n{out}")
        if hung:
            raise AssertionError(f"{where} did not exit within {timeout} s of SIGINT; output:\n{out}")
        if proc.returncode not in tuple(ok_returncodes):
            raise AssertionError(f"{where} exited with code {proc.returncode} after SIGINT; output:\n{out}")
    return out


def wait_for_output(proc: RosProcess, text: str, timeout: float = 10.0) -> str:
    """Wait until ``text`` appears in the child's output; return the output.

    Raise ``AssertionError`` with the output if the child exits first or ``timeout`` s pass.
    """
    deadline = time.monotonic() + timeout
    while True:
        out = proc.output()
        if text in out:
            return out
        if proc.poll() is not None:
            raise AssertionError(f"child `{proc.description}` exited (code {proc.returncode}) "
                                 f"before printing {text!r}; output:\n{out}")
        if time.monotonic() > deadline:
            raise AssertionError(f"child `{proc.description}` did not print {text!r} within {timeout} s; "
                                 f"output:\n{out}")
        time.sleep(0.05)


def kill_quietly(proc: RosProcess) -> None:
    """Teardown safety net: make sure a child is gone, whatever state it is in."""
    if proc.poll() is None:
        proc.kill()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass


# ---------------------------------------------------------------------------------------------
# rclpy in the test process


@pytest.fixture
def rclpy_node(ros_env):
    """A node in a fresh rclpy context on the session's domain; destroyed after the test."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = rclpy.create_node(f"gearloss_test_{uuid.uuid4().hex[:8]}", context=ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        ctx.try_shutdown()


def spin_until(node, predicate: Callable[[], bool], timeout: float = 10.0, *, step: float = 0.05) -> bool:
    """Spin ``node`` (its own context) until ``predicate()`` is true or ``timeout`` s pass.

    Returns the final value of ``predicate()``; callers assert on it with their own message.
    """
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return bool(predicate())
            executor.spin_once(timeout_sec=min(step, remaining))
        return True
    finally:
        executor.remove_node(node)
        executor.shutdown()


def wait_for_future(node, future, timeout: float = 10.0):
    """Spin until an rclpy future is done; return its result (raise AssertionError on timeout)."""
    if not spin_until(node, future.done, timeout):
        raise AssertionError(f"future not done within {timeout} s")
    return future.result()


def call_service(node, client, request, timeout: float = 10.0, attempts: int = 2):
    """Call an (idempotent) service and spin until its response; the request is sent again if
    no response came within ``timeout`` (``attempts`` times in all; AssertionError after the
    last). ``service_is_ready()`` can be true before the server has matched the client's
    response reader, and DDS then drops the response of a request sent at once (see
    ros2/rmw_fastrtps#238, ros2/rmw_cyclonedds#74): seen once in this suite under load."""
    for _ in range(attempts):
        future = client.call_async(request)
        if spin_until(node, future.done, timeout):
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f"no response within {attempts} x {timeout} s")


@pytest.fixture(scope="module")
def ros_context(ros_env):
    """A module-wide rclpy context on the session's domain (for tests with their own nodes)."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    yield ctx
    ctx.try_shutdown()


def assert_fields_equal(got, expected, path: str = "msg", *, rel: float = 1e-9,
                        abs_tol: float = 1e-12) -> None:
    """Decoded message fields (nested dicts and lists of plain values) against expected ones,
    field by field: floats to ``rel``/``abs_tol`` (NaN equals NaN), everything else exactly;
    ``got`` may have more fields than ``expected``. The message names the first differing
    field's path."""
    import math

    if isinstance(expected, dict):
        assert set(got) >= set(expected), f"{path}: missing {set(expected) - set(got)}"
        for k, v in expected.items():
            assert_fields_equal(got[k], v, f"{path}.{k}", rel=rel, abs_tol=abs_tol)
    elif isinstance(expected, list):
        assert len(got) == len(expected), f"{path}: length {len(got)} != {len(expected)}"
        for i, (g, e) in enumerate(zip(got, expected)):
            assert_fields_equal(g, e, f"{path}[{i}]", rel=rel, abs_tol=abs_tol)
    elif isinstance(expected, float):
        if math.isnan(expected):
            assert math.isnan(got), f"{path}: {got} != NaN"
        else:
            assert got == pytest.approx(expected, rel=rel, abs=abs_tol), \
                f"{path}: {got} != {expected}"
    else:
        assert got == expected, f"{path}: {got!r} != {expected!r}"
