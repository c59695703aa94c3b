"""The demo: replay a bundled drive cycle into the live node and see where the energy went.

``python -m gearloss_ros.demo [--bag DIR] [--start S] [--duration D] [--offline]``

1. starts ``gearloss_monitor`` (``use_sim_time``) and ``gearloss-replay`` as child processes on a
   DDS domain of their own (localhost only), collects the node's ``losses`` in this process;
2. analyses the same window of the bag offline with the core (``gearloss analyze``) and checks the
   node's losses against it sample by sample;
3. prints where the energy went (per stage, meshes vs bearings, sliding vs rolling).

Without ROS 2 (``rclpy`` not importable) or with ``--offline`` it does step 2 and 3 only.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


REPO = Path(__file__).resolve().parents[1]
DEFAULT_BAG = REPO / "bags" / "urban"


def replay_into_live_node(bag: Path, start: float, duration: float, logs: Path,
                          loss_model: str | None = None) -> dict[int, tuple] | None:
    """Replay a window of a bag at 1× into a live node (both child processes, a DDS domain of
    their own); returns {stamp_ns: (valid, total_loss, oil_temperature, gear, receive time s)}
    of the node's ``losses``, or None if the node did not start."""
    import rclpy
    from gearloss_msgs.msg import GearTrainLoss
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from .child_env import ros_child_env

    domain = 1 + os.getpid() % 101  # not the user's default domain: the demo talks to no one
    env = ros_child_env(domain)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("gearloss_demo", context=ctx)
    got: dict[int, tuple] = {}

    def on_loss(m):
        got[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = (
            m.valid, m.total_loss, m.oil_temperature, m.gear, time.monotonic())

    node.create_subscription(GearTrainLoss, "losses", on_loss,
                             QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    mon_log = open(logs / "node.log", "wb")
    # the exact evaluator, as the offline analysis this demo compares with sample by sample
    ros_args = ["--ros-args", "-p", "use_sim_time:=true", "-p", "evaluator:=exact"]
    if loss_model:
        ros_args += ["-p", f"loss_model:={loss_model}"]
    mon = subprocess.Popen([sys.executable, "-m", "gearloss_ros.monitor_node", *ros_args],
                           env=env, stdout=mon_log, stderr=subprocess.STDOUT)
    rep = None
    try:
        deadline = time.monotonic() + 30
        while node.count_publishers("losses") < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if node.count_publishers("losses") < 1:
            print("the node did not come up; its log:\n" + (logs / "node.log").read_text())
            return None
        print(f"node up; replaying {duration:g} s of {bag.name} from {start:g} s at 1x ...",
              flush=True)
        rep = subprocess.Popen([sys.executable, "-m", "gearloss_ros.replay", str(bag), "--rate",
                                "1", "--start", str(start), "--duration", str(duration),
                                "--wait-for", "input_shaft", "--wait-for", "gear",
                                "--wait-for", "oil_temperature", "--wait-for", "clock"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
        while rep.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        t_end = time.monotonic() + 2.0  # the node's last answers
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        print(rep.stdout.read().strip())
    finally:
        for p in (rep, mon):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
        mon_log.close()
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    return got


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m gearloss_ros.demo",
                                 description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--bag", type=Path, default=DEFAULT_BAG, help="drive-cycle bag to replay")
    ap.add_argument("--start", type=float, default=0.0, help="window start in the bag, s")
    ap.add_argument("--duration", type=float, default=30.0, help="window length, s")
    ap.add_argument("--offline", action="store_true", help="no live node, offline analysis only")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    from gearloss_core import cli
    from gearloss_core.chain import TransmissionModel
    from gearloss_core.gearbox.transmission import parse_gear

    from . import analyze as an

    live = not args.offline
    if live:
        try:
            import gearloss_msgs.msg  # noqa: F401
            import rclpy  # noqa: F401
        except ImportError as exc:
            print(f"ROS 2 not available ({exc}): offline analysis only")
            live = False
    with tempfile.TemporaryDirectory(prefix="gearloss-demo-") as tmp:
        tmp = Path(tmp)
        got = replay_into_live_node(args.bag, args.start, args.duration, tmp) if live else None
        # Offline, with the gear/temperature in effect when each sample arrived (what the node
        # sees): the live and offline losses must then agree sample by sample.
        sm = an.analyze(args.bag, tmp / "offline", model=TransmissionModel(
            None, cli.DEFAULT_LOSS_MODEL), sync="receive" if got is not None else "stamp",
            start_s=args.start, duration_s=args.duration, plot=False, write_csv=got is not None)
        print()
        print(an.format_summary(sm))
        if got is not None:
            with open(tmp / "offline" / "losses.csv", newline="") as fh:
                rows = list(csv.DictReader(fh))
            answered = [r for r in rows if int(r["stamp_ns"]) in got]
            both = [r for r in answered if r["valid"] == "1" and got[int(r["stamp_ns"])][0]]
            rel = np.array([abs(got[int(r["stamp_ns"])][1] - float(r["total_loss"]))
                            / max(abs(float(r["total_loss"])), 1e-9) for r in both])
            off = [r for r, e in zip(both, rel) if e > 1e-6]
            # did the node compute those with other inputs (a gear or temperature message that
            # reached it in another order than the bag's receive times say)?
            other_inputs = sum(1 for r in off if (
                abs(got[int(r["stamp_ns"])][2] - float(r["oil_temperature_c"])) > 1e-9
                or got[int(r["stamp_ns"])][3] != parse_gear(r["gear"])))
            print(f"\nlive node: answered {len(answered)} of {len(rows)} shaft samples "
                  f"({len(rows) - len(answered)} dropped); of the {len(both)} samples with "
                  f"losses {len(both) - len(off)} equal the offline core to 1e-6 relative"
                  + (f"; {len(off)} differ by up to {rel.max():.1e}, {other_inputs} of them "
                     f"computed by the node with another oil temperature or gear (an input "
                     f"message that reached it in another order than recorded)" if off else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
