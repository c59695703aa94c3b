"""Soak benchmark of the ``gearloss_monitor`` node over real DDS (node in its own process).

JointState samples are published at a fixed rate (default 100 Hz, the bundled bags' rate) for
N minutes (default 10) with the gear and oil temperature refreshed every 0.1 s; the resident set
size (VmRSS of /proc/<pid>/status) of the node process is sampled every second.

Reported: samples sent, answered and valid (every sample must be answered: reliable QoS end to
end), the node's dropped-sample estimate from its /diagnostics, RSS at start, after the warm-up
and at the end, the growth after the warm-up (median of the last 30 s minus median of the 30 s
after the warm-up) and its linear slope, and the machine's load average (the machine may be
shared: the figures are only comparable at a similar load).

    .venv/bin/python benchmarks/bench_soak.py                  # 10 min at 100 Hz
    .venv/bin/python benchmarks/bench_soak.py --minutes 1 --rate 50

Not a timed test: run it by hand or through benchmarks/run_all.py (``--soak-minutes``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))

import ros_helpers  # noqa: E402
from bench_node import Bench  # noqa: E402


def rss_mb(pid: int) -> float:
    """Resident set size of a process, MB (VmRSS, Linux)."""
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def slope_mb_per_h(ts, values) -> float:
    n = len(ts)
    if n < 2:
        return float("nan")
    mt, mv = sum(ts) / n, sum(values) / n
    den = sum((t - mt) ** 2 for t in ts)
    return sum((t - mt) * (v - mv) for t, v in zip(ts, values)) / den * 3600 if den else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="soak duration (default 10)")
    ap.add_argument("--rate", type=float, default=100.0, help="input rate, Hz (default 100)")
    ap.add_argument("--warmup", type=float, default=60.0,
                    help="seconds excluded from the growth figure (default 60)")
    ap.add_argument("--loss-model", default=None, help="node's loss_model (default: the node's)")
    args = ap.parse_args(argv)
    duration = 60.0 * args.minutes
    if duration < args.warmup + 60.0:
        raise SystemExit("--minutes must leave at least 60 s after the warm-up")

    os.environ.update(ros_helpers.ros_settings())
    for name in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        os.environ.pop(name, None)
    import rclpy
    from rclpy.context import Context

    ros_args = ["-p", "diagnostics_period_s:=5.0"]
    if args.loss_model:
        ros_args += ["-p", f"loss_model:={args.loss_model}"]
    proc = ros_helpers.start_node("gearloss_ros.monitor_node", ros_args=ros_args)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_helpers.DOMAIN_ID)
    bench = Bench(rclpy, ctx)
    samples: list[tuple[float, float]] = []
    stop = threading.Event()

    def sampler(t0):
        while not stop.is_set():
            try:
                samples.append((time.monotonic() - t0, rss_mb(proc.pid)))
            except OSError:
                return
            stop.wait(1.0)

    try:
        deadline = time.monotonic() + 30
        while (bench.shaft.get_subscription_count() == 0
               or bench.node.count_publishers("losses") == 0):
            if time.monotonic() > deadline or proc.poll() is not None:
                print(proc.output(), file=sys.stderr)
                raise SystemExit("monitor node not discovered")
            bench.spin_for(0.05)
        bench.spin_for(0.5)
        load0 = os.getloadavg()
        t0 = time.monotonic()
        th = threading.Thread(target=sampler, args=(t0,), daemon=True)
        th.start()
        run = bench.run(args.rate, duration, drain=5.0)
        sent, got, lat = run["sent"], run["answered"], list(bench.latency)  # lat: s
        stop.set()
        th.join(timeout=5)
        load1 = os.getloadavg()
        drops = [float(v.get("dropped samples estimate", "nan")) for v in bench.node_rate]
        after = [(t, v) for t, v in samples if t >= args.warmup]
        first = [v for t, v in after if t < args.warmup + 30.0]
        last = [v for t, v in after if t >= after[-1][0] - 30.0]
        growth = statistics.median(last) - statistics.median(first)
        print(f"gearloss_monitor soak: {args.minutes:g} min at {args.rate:g} Hz (loss model "
              f"{args.loss_model or 'node default'}, domain {ros_helpers.DOMAIN_ID})")
        print(f"samples: {sent} sent, {got} answered ({sent - got} unanswered), "
              f"{bench.valid} valid; node's dropped-sample estimate {sum(drops):.0f}")
        if lat:
            print(f"latency: median {statistics.median(lat) * 1e3:.2f} ms, max "
                  f"{max(lat) * 1e3:.1f} ms")
        print(f"node RSS: start {samples[0][1]:.1f} MB, after {args.warmup:g} s warm-up "
              f"{statistics.median(first):.1f} MB, end {statistics.median(last):.1f} MB, max "
              f"{max(v for _, v in samples):.1f} MB ({len(samples)} samples, 1 per s)")
        print(f"growth after warm-up: {growth:+.2f} MB (slope {slope_mb_per_h(*zip(*after)):+.2f}"
              f" MB/h)")
        print(f"load average (1, 5, 15 min): start {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f},"
              f" end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} on {os.cpu_count()} CPUs")
        ok = got == sent and growth <= 5.0
        print("result:", "ok (every sample answered, growth <= 5 MB)" if ok else "FAILED")
        return 0 if ok else 1
    finally:
        stop.set()
        bench.executor.shutdown()
        bench.node.destroy_node()
        ctx.try_shutdown()
        out = ros_helpers.stop_process(proc, check=False)
        if proc.returncode != 0:
            print(out, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
