"""A realtime plant tick (sim_node/rig/plant_node.py) publishes its sample first; the display's draw and
the progress report wait until the sample is answered (or the next tick), so neither eats the
controller's time to answer.

Measured before (doc/scheduling.md): a progress write took 0.3 ms typically and 3 ms in one of a
hundred, and ran between the tick and its sample's publication: every 300th answer came late.
"""

from __future__ import annotations

import threading
import time

import pytest

from conftest import REPO

pytest.importorskip("rclpy")

PAPER = str(REPO / "config" / "paper.yaml")


@pytest.fixture
def plant(ros_env, tmp_path):
    import rclpy
    from rclpy.parameter import Parameter

    from sim_node.rig.plant_node import PlantNode

    ctx = rclpy.Context()
    ctx.init(args=["--ros-args", "--params-file", PAPER])
    node = PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("run_dir", value=str(tmp_path)),
        Parameter("progress_path", value=str(tmp_path / "progress.json"))])
    try:
        yield node
    finally:
        node.destroy_node()
        ctx.try_shutdown()


@pytest.mark.dds
@pytest.mark.timeout(60)
def test_a_realtime_tick_publishes_its_sample_before_the_display_draws(plant):
    events: list[str] = []
    plant.odom_pub.publish = lambda data: events.append("odom")
    plant.display.draw = lambda k, *rest: events.append(f"draw {k}")
    plant.display.next_k = 0
    plant._tick_j, plant._rt_done = 0, False        # what _run_realtime sets before its timer starts
    plant._on_tick()                                # j = 0: sample 0 out
    plant._on_tick()                                # j = 1: integrate sample 0, sample 1 out
    assert events == ["odom", "odom"]               # the draw of sample 0 is owed, not done before odom 1
    plant._on_cmd(plant._cmd.encode_speeds(plant.h_ns, (400.0,) * 4))     # sample 1 answered
    assert events == ["odom", "odom", "draw 0"]     # ... in the slack before the next tick
    plant.display.next_k = 1
    plant._on_tick()                                # j = 2: nothing owed (draw of sample 1 captured)
    plant._on_tick()                                # j = 3: no answer to 2: the owed draw runs first
    assert events == ["odom", "odom", "draw 0", "odom", "draw 1", "odom"]


def test_progress_in_the_background_is_written_off_the_callers_thread(tmp_path):
    from sim_node.rig.progress import WRITE_PERIOD_S, ProgressWriter, read_progress

    w = ProgressWriter(tmp_path / "p.json", 2000, 0.001, background=True)
    threads: list[str] = []
    write = w.write
    w.write = lambda k, done=False: (threads.append(threading.current_thread().name), write(k, done))
    w.start()                                       # the first report: the caller's, at once
    assert read_progress(tmp_path / "p.json").k == 0
    time.sleep(WRITE_PERIOD_S)
    w.tick(100)                                     # due: handed to the writer thread
    deadline = time.monotonic() + 10.0
    while read_progress(tmp_path / "p.json").k != 100 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert read_progress(tmp_path / "p.json").k == 100
    assert threads == [threading.current_thread().name, "progress"]
    w.finish(2000)                                  # the last report: the caller's, after the thread ended
    assert read_progress(tmp_path / "p.json").done and threads[-1] == threading.current_thread().name
    assert not any(t.name == "progress" for t in threading.enumerate())
