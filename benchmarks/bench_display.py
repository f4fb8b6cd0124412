"""What the plant's display output (vehicle markers, trail, /tf) costs the 1 kHz loop.

    PYTHONPATH=. python benchmarks/bench_display.py [--duration 10] [--pairs 3] [--domain 58] [--micro-only]

1. micro: :meth:`sim_node.rig.display.DisplayPublisher.draw` in-process, with a
   subscriber so every lazy publisher is active (markers built, encoded and
   written to DDS at 30 Hz, the trail at 10 Hz of sim time): mean time per
   call, and the cost per 1 kHz step averaged over a run (what the loop pays);
2. macro: ``run_sil`` lockstep runs as ``quadsil run`` does them (recorded, so
   the recorder subscribes every display topic), alternating ``display_rate``
   30 and 0 (``--pairs`` each), median steps/s of each and the difference.
   On a shared 2-core machine run-to-run noise is several %, so the micro
   figure is the one to quote; the macro one says it drowns in that noise.

No assertions (shared, noisy machine).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def micro(steps: int = 20_000, domain: int = 58) -> dict[str, float]:
    import rclpy
    from nav_msgs.msg import Path as PathMsg
    from rclpy.signals import SignalHandlerOptions
    from visualization_msgs.msg import MarkerArray

    from sim_node.rig.display import MARKERS_TOPIC, TRAIL_TOPIC, DisplayPublisher, display_qos
    from sim_node.plant.config import PLANT_SCHEMA, plant_setup

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("bench_plant", context=ctx)
        viewer = rclpy.create_node("bench_viewer", context=ctx)
        subs = [viewer.create_subscription(MarkerArray, "/" + MARKERS_TOPIC, lambda m: None, display_qos()),
                viewer.create_subscription(PathMsg, "/" + TRAIL_TOPIC, lambda m: None, display_qos())]
        values = {k: s.default for k, s in PLANT_SCHEMA.items()}
        setup = plant_setup(values)
        dyn = setup.make_dynamics()
        disp = DisplayPublisher(node, values, setup.h)
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not (disp.markers_pub.publisher.get_subscription_count()
                                              and disp.trail_pub.publisher.get_subscription_count()):
            time.sleep(0.01)
        disp.markers_pub.refresh()
        disp.trail_pub.refresh()
        w = (200.0, 210.0, 220.0, 230.0)
        calls, spent = 0, 0
        t_all = time.perf_counter_ns()
        for k in range(steps):
            if k == disp.next_k:
                t = time.perf_counter_ns()
                disp.draw(k, dyn.state, w, 9.81)
                spent += time.perf_counter_ns() - t
                calls += 1
            dyn.step((9.81, 0.0, 0.0, 0.0), 0.0)
        loop_ns = time.perf_counter_ns() - t_all
        del subs
        return {"steps": steps, "draw_calls": calls, "markers": disp.drawn, "trail": disp.trail_published,
                "draw_mean_us": spent / calls / 1e3, "per_step_us": spent / steps / 1e3,
                "plant_step_us_without_ros": (loop_ns - spent) / steps / 1e3}
    finally:
        rclpy.try_shutdown(context=ctx)


def macro(duration: float, pairs: int, domain: int) -> dict[str, list[float]]:
    from sim_node.rig.sil import SilConfig, run_sil

    rates: dict[str, list[float]] = {"on": [], "off": []}
    for i in range(pairs):
        for key, rate in (("on", 30.0), ("off", 0.0)):
            with tempfile.TemporaryDirectory(prefix="bench-display-") as d:
                r = run_sil(SilConfig("paper", "proposed", duration, "lockstep", Path(d) / "run", record=True,
                                      sample_log=False, domain_id=domain + 1, plant_overrides={"display_rate": rate}))
                s = r.summary or {}
                rates[key].append(float(s.get("steps_per_s") or 0.0))
                print(f"  pair {i + 1} display {key:>3}: {rates[key][-1]:,.0f} steps/s", flush=True)
    return rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--domain", type=int, default=58)
    ap.add_argument("--micro-only", action="store_true")
    args = ap.parse_args()
    m = micro(domain=args.domain)
    print(f"micro: {m['draw_calls']} draw calls over {m['steps']} steps ({m['markers']} marker arrays, "
          f"{m['trail']} trails): {m['draw_mean_us']:.1f} us per call, {m['per_step_us']:.2f} us per step "
          f"(the plant's own step without ROS: {m['plant_step_us_without_ros']:.1f} us)")
    if args.micro_only:
        return
    rates = macro(args.duration, args.pairs, args.domain)
    on, off = statistics.median(rates["on"]), statistics.median(rates["off"])
    step_us = 1e6 / on if on else float("nan")
    print(f"macro (recorded lockstep, {args.duration:g} s, median of {args.pairs}): display on {on:,.0f} steps/s, "
          f"off {off:,.0f} steps/s ({(off - on) / off * 100 if off else float('nan'):+.1f} % slower with display)")
    print(f"display cost per step {m['per_step_us']:.2f} us = {m['per_step_us'] / step_us * 100:.2f} % of a "
          f"{step_us:.0f} us lockstep step")


if __name__ == "__main__":
    main()
