"""Benchmark of the ``gearloss_monitor`` node over real DDS (node in its own process).

1. Latency input -> ``losses`` at 100 Hz and at 1 kHz, ``--duration`` s each (default 60),
   ``--repeats`` times (default 3): JointState samples published at a fixed rate from a thread
   of this process; latency = receive time of the GearTrainLoss in this process minus the
   publish time of its sample (one clock, ``time.perf_counter``), over the *valid* answers.
   Reported: p50 and p99 (median over the repeats) and the share of the samples sent that were
   answered valid (median and worst repeat).
2. Throughput: the input rate is stepped up (``--rates``, ``--step`` s per step, ``--repeats``
   times); reported: the highest rate at which every sample of every repeat was answered valid.
3. With ``--floor``: the same latency runs (once each) against an *echo* node instead (a minimal
   rclpy process that answers each sample at once with a GearTrainLoss carrying its header): the
   transport and this client's own overhead (its executor wake-up, the publisher thread sharing
   its interpreter), which the latencies above include and the node does not cause.

The node's own time per sample is reported from its ``rate`` diagnostics: ``solve`` (evaluation
and message mapping) and ``processing`` (its whole callback, take to publish, per sample of the
batch).

The node's evaluator is ``--evaluator`` (``table``, the node's default, or ``exact``); its loss
table is loaded from the cache (``$GEARLOSS_CACHE_DIR``, else ``$XDG_CACHE_HOME/gearloss``),
built there first if missing (not timed). The samples sweep gear 4 over 1000-3000 rpm and
-150...+350 N*m at 85 degC (inside the table's domain). Goal of issue 9: p99 < 5 ms and 100 %
answered valid at 1 kHz for 60 s.

    .venv/bin/python benchmarks/bench_node.py                        # table, 60 s x 3
    .venv/bin/python benchmarks/bench_node.py --evaluator exact --duration 10 --repeats 1

Uses tests/ros_helpers.py for the DDS isolation (own domain id, localhost discovery) and the
child-process environment. The machine's load matters (other processes share its cores):
``os.getloadavg()`` is printed with the results.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import struct
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import ros_helpers  # noqa: E402

RPM = math.pi / 30.0


class Bench:
    def __init__(self, rclpy, ctx):
        from gearloss_msgs.msg import GearState, GearTrainLoss
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState, Temperature

        self.node = rclpy.create_node("gearloss_bench", context=ctx)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.shaft = self.node.create_publisher(JointState, "input_shaft", qos)
        from gearloss_ros.qos import GEAR_STATE_QOS

        self.gear = self.node.create_publisher(GearState, "gear", GEAR_STATE_QOS)
        self.temp = self.node.create_publisher(Temperature, "oil_temperature", qos)
        # the answers as CDR bytes: at receipt only their stamp is read (decoded after the run)
        self.loss_sub = self.node.create_subscription(GearTrainLoss, "losses", self._on_loss,
                                                      qos, raw=True)
        self.GearTrainLoss = GearTrainLoss
        from diagnostic_msgs.msg import DiagnosticArray
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.node_rate: list[dict] = []
        self.node_solver: list[dict] = []
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.JointState, self.GearState, self.Temperature = JointState, GearState, Temperature
        self.sent: dict[tuple[int, int], float] = {}
        self.received: list[tuple[float, float, bytes]] = []   # (receipt, publish time, CDR)
        self.latency: list[float] = []   # of valid answers
        self.answered = 0
        self.valid = 0
        self.evaluators: dict[str, int] = {}
        self.invalid: dict[str, int] = {}   # invalid answers by status
        self.last_invalid = ""
        self.lock = threading.Lock()

    def _on_loss(self, data: bytes):
        # this process must not be the bottleneck: one executor wake-up per batch of answers
        # (an rclpy spin_once costs more than a message), the waiting ones taken directly; each
        # answer is kept as bytes with its receipt time and decoded after the run (_tally)
        self._record(data)
        sub = self.loss_sub
        while True:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            self._record(taken[0])

    def _record(self, data: bytes):
        t = time.perf_counter()
        # CDR: 4-byte encapsulation, then header.stamp (int32 sec, uint32 nanosec)
        key = struct.unpack_from("<iI", data, 4)
        with self.lock:
            t_pub = self.sent.get(key)
            if t_pub is None:  # late replies of an earlier run are ignored
                return
            self.answered += 1
            self.received.append((t, t_pub, data))

    def _tally(self):
        """Decode the answers of the run (after it) and count them."""
        from rclpy.serialization import deserialize_message

        for t, t_pub, data in self.received:
            msg = deserialize_message(data, self.GearTrainLoss)
            if not msg.valid:
                why = msg.status.split(" (")[0][:60]
                self.last_invalid = msg.status
                self.invalid[why] = self.invalid.get(why, 0) + 1
            else:
                self.valid += 1
                self.latency.append(t - t_pub)
                self.evaluators[msg.evaluator] = self.evaluators.get(msg.evaluator, 0) + 1

    def _on_diagnostics(self, arr):
        for s in arr.status:
            v = {kv.key: kv.value for kv in s.values}
            if s.name.endswith(": rate") and float(v["input rate Hz"]) > 0:
                self.node_rate.append(v)
            elif s.name.endswith(": solver"):
                self.node_solver.append(v)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    @staticmethod
    def _stamp(msg, ns):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)

    def publish_state(self):
        g = self.GearState(gear=4, shift_in_progress=False)
        t = self.Temperature(temperature=85.0)
        now = time.time_ns()
        self._stamp(g, now)
        self._stamp(t, now)
        self.gear.publish(g)
        self.temp.publish(t)

    def run(self, rate_hz: float, duration: float, drain: float = 3.0) -> dict:
        """Publish at rate_hz for duration s (from a thread) while spinning."""
        with self.lock:
            self.sent.clear()
            self.latency.clear()
            self.answered = self.valid = 0
            self.received.clear()
            self.evaluators.clear()
            self.invalid.clear()
        self.node_rate.clear()
        self.publish_state()
        self.spin_for(0.3)
        stop = threading.Event()
        n = int(round(duration * rate_hz))

        def publisher():
            period = 1.0 / rate_hz
            t0 = time.perf_counter()
            last_state = t0
            for k in range(n):
                target = t0 + k * period
                while (now := time.perf_counter()) < target:
                    time.sleep(min(target - now, 0.002))
                if now - last_state > 0.1:
                    self.publish_state()
                    last_state = now
                m = self.JointState(name=["input_shaft"],
                                    velocity=[(1000.0 + 2000.0 * (k % 101) / 100) * RPM],
                                    effort=[-150.0 + 500.0 * (k % 53) / 52])
                ns = time.time_ns()
                self._stamp(m, ns)
                key = (m.header.stamp.sec, m.header.stamp.nanosec)
                with self.lock:
                    self.sent[key] = time.perf_counter()
                self.shaft.publish(m)
            stop.set()

        th = threading.Thread(target=publisher, daemon=True)
        th.start()
        while not stop.is_set():
            self.executor.spin_once(timeout_sec=0.005)
        th.join()
        end = time.monotonic() + drain
        while time.monotonic() < end and self.answered < len(self.sent):
            self.executor.spin_once(timeout_sec=0.005)
        self.spin_for(0.3)   # the node's diagnostics of the last window
        with self.lock:
            self._tally()
            lat = sorted(self.latency)
            return {"rate": rate_hz, "sent": len(self.sent), "answered": self.answered,
                    "valid": self.valid, "share_valid": self.valid / max(len(self.sent), 1),
                    "p50": pct(lat, 0.50) if lat else math.nan,
                    "p99": pct(lat, 0.99) if lat else math.nan,
                    "max": lat[-1] if lat else math.nan, "evaluators": dict(self.evaluators),
                    "node": self.node_solve_ms(), "invalid": dict(self.invalid)}

    def node_solve_ms(self) -> str:
        """Per-sample evaluation and processing times reported by the node's own diagnostics
        (last run; medians over its diagnostics windows)."""
        if not self.node_rate:
            return "n/a"
        out = []
        for what in ("solve", "processing", "processing cpu"):
            if f"{what} time median ms" not in self.node_rate[0]:
                continue
            med = statistics.median(float(v[f"{what} time median ms"]) for v in self.node_rate)
            worst = (f", {max(float(v[f'{what} time max ms']) for v in self.node_rate):.2f} ms "
                     "max" if f"{what} time max ms" in self.node_rate[0] else "")
            out.append(f"{what} {med:.3f} ms median{worst}")
        return "per sample: " + ", ".join(out)


ECHO_NODE = '''
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from gearloss_msgs.msg import GearTrainLoss
from gearloss_ros.monitor_node import LOSSES_QOS
from gearloss_ros.node_inputs import SHAFT_QOS
rclpy.init()
node = rclpy.create_node("gearloss_echo")
pub = node.create_publisher(GearTrainLoss, "losses", LOSSES_QOS)
out = GearTrainLoss(valid=True, evaluator="echo")
def echo(msg):   # drains the queue, as the monitor does: one executor wake-up per batch
    while msg is not None:
        out.header = msg.header
        pub.publish(out)
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        msg = taken[0] if taken is not None else None
sub = node.create_subscription(JointState, "input_shaft", echo, SHAFT_QOS)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evaluator", choices=("table", "exact"), default="table",
                    help="the node's evaluator parameter (default: table, the node's default)")
    ap.add_argument("--loss-model", default=None, help="node's loss_model (default: the node's)")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="duration of each latency run at 100 Hz and 1 kHz, s (default 60)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of every run (default 3)")
    ap.add_argument("--rates", default="100,200,500,1000,1500,2000,3000,5000",
                    help="throughput steps, Hz (stops at the first one not fully answered)")
    ap.add_argument("--step", type=float, default=10.0, help="duration of one throughput step, s")
    ap.add_argument("--floor", action="store_true",
                    help="also measure the transport + client floor with an echo node")
    ap.add_argument("--no-throughput", action="store_true", help="skip the throughput steps")
    ap.add_argument("--node-root", default=str(ROOT),
                    help="checkout whose gearloss_ros the node runs (default: this one), e.g. "
                         "another branch's, for A/B runs with the same client")
    args = ap.parse_args(argv)

    os.environ.update(ros_helpers.ros_settings())
    for name in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        os.environ.pop(name, None)
    import rclpy
    from rclpy.context import Context

    ros_args = ["-p", f"evaluator:={args.evaluator}"]
    if args.loss_model:
        ros_args += ["-p", f"loss_model:={args.loss_model}"]
    node_env = ros_helpers.ros_child_env({"PYTHONPATH": args.node_root})
    proc = ros_helpers.start_node("gearloss_ros.monitor_node", ros_args=ros_args,
                                  env=node_env, cwd=args.node_root)
    print(f"node from {args.node_root}")
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_helpers.DOMAIN_ID)
    bench = Bench(rclpy, ctx)
    try:
        deadline = time.monotonic() + 1200   # a first start may build the loss table
        while (bench.shaft.get_subscription_count() == 0
               or bench.node.count_publishers("losses") == 0):
            if time.monotonic() > deadline or proc.poll() is not None:
                print(proc.output(), file=sys.stderr)
                raise SystemExit("monitor node not discovered")
            bench.spin_for(0.05)
        bench.spin_for(0.5)
        bench.run(10.0, 1.0)  # warm-up
        for line in proc.output().splitlines():
            if "loss table" in line:
                print("node:", line.split("]: ", 1)[-1])

        print(f"gearloss_monitor benchmark: evaluator {args.evaluator}, loss model "
              f"{args.loss_model or 'node default'}, {args.duration:g} s x {args.repeats} per "
              f"rate, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start "
              f"(domain {ros_helpers.DOMAIN_ID})")
        latency_runs(bench, args.duration, args.repeats)
        if args.no_throughput:
            return 0

        best = 0.0
        print(f"throughput ({args.step:g} s x {args.repeats} per rate; answered valid / sent):")
        for rate in [float(r) for r in args.rates.split(",")]:
            runs = [bench.run(rate, args.step) for _ in range(args.repeats)]
            ok = all(r["valid"] == r["sent"] for r in runs)
            print(f"  {rate:7.1f} Hz: " + ", ".join(f"{r['valid']}/{r['sent']}" for r in runs)
                  + f"; p99 {statistics.median(r['p99'] for r in runs) * 1e3:.2f} ms"
                  + ("" if ok else "  (not all answered valid)"))
            if not ok:
                break
            best = rate
        print(f"highest input rate with every sample answered valid: {best:g} Hz "
              f"(load average {os.getloadavg()[0]:.1f} at the end)")
    finally:
        out = ros_helpers.stop_process(proc, check=False)
        if proc.returncode != 0:
            print(out, file=sys.stderr)
        if args.floor:
            floor(bench, args.duration)
        bench.executor.shutdown()
        bench.node.destroy_node()
        ctx.try_shutdown()
    return 0


def latency_runs(bench, duration: float, repeats: int, label: str = "latency") -> None:
    for rate in (100.0, 1000.0):
        runs = [bench.run(rate, duration) for _ in range(repeats)]
        for r in runs:
            print(f"  {rate:6g} Hz run: {r['valid']}/{r['sent']} valid "
                  f"({r['answered']} answered), p50 {r['p50'] * 1e3:.2f} ms, "
                  f"p99 {r['p99'] * 1e3:.2f} ms, max {r['max'] * 1e3:.1f} ms, "
                  f"answered by {r['evaluators']}; node: {r['node']}"
                  + (f"; invalid: {r['invalid']} (last: {bench.last_invalid})"
                     if r["invalid"] else ""))
        med = {k: statistics.median(r[k] for r in runs) for k in ("p50", "p99", "share_valid")}
        worst = min(r["share_valid"] for r in runs)
        print(f"{label} @ {rate:g} Hz (median of {len(runs)}): p50 {med['p50'] * 1e3:.2f} "
              f"ms, p99 {med['p99'] * 1e3:.2f} ms; answered valid {med['share_valid']:.2%} "
              f"(worst repeat {worst:.2%})")


def floor(bench, duration: float) -> None:
    """The latency runs against the echo node (the monitor stopped first): transport and
    client overhead, not the node's."""
    echo = ros_helpers.start_python(["-c", ECHO_NODE])
    try:
        deadline = time.monotonic() + 60
        while bench.shaft.get_subscription_count() == 0 or \
                bench.node.count_publishers("losses") == 0:
            if time.monotonic() > deadline or echo.poll() is not None:
                print(echo.output(), file=sys.stderr)
                return
            bench.spin_for(0.05)
        bench.spin_for(0.5)
        latency_runs(bench, duration, 1, label="floor (echo node: transport + client)")
    finally:
        ros_helpers.stop_process(echo, check=False)


if __name__ == "__main__":
    sys.exit(main())
