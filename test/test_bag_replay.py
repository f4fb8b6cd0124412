"""``replay``: a subscriber gets the recorded messages in order, with their stamps, at the requested rate.

Domain ids 45-46.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bag_fake_publisher import headless_series, write_series_bag  # noqa: E402
from conftest import DOMAIN_OFFSET, make_ros_env  # noqa: E402

#: every test here starts DDS participants or processes (conftest.py: the tiers)
pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parent.parent
STEPS = 1000


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    res, h = headless_series(STEPS)
    b = tmp_path_factory.mktemp("replay") / "bag"
    write_series_bag(b, res.series, h, run_info={"controller": "proposed"})
    return b


class Probe:
    """Raw subscriptions in a private context: (stamp from the CDR, steady receive time) per topic."""

    def __init__(self, domain: int, topics: dict[str, type]) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from sim_node.bag.storage import cdr_stamp_ns

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.ctx = rclpy.Context()
        self.ctx.init(domain_id=domain)
        self.node = rclpy.create_node("probe", context=self.ctx)
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        self.got: dict[str, list] = {t: [] for t in topics}
        for t, cls in topics.items():
            self.node.create_subscription(
                cls, t, lambda raw, t=t: self.got[t].append((cdr_stamp_ns(raw), time.monotonic())), qos, raw=True)
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = False
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _spin(self) -> None:
        while not self._stop:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop = True
        self.th.join(5)
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def replay(domain: int, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sim_node.bag.replay", *map(str, args)],
                            env=make_ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.timeout(120)
def test_replay_in_order_with_stamps_at_rate(bag):
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    probe = Probe(DOMAIN_OFFSET + 45, {"/odom": Odometry, "/clock": Clock, "/controller/internals": JointState})
    try:
        p = replay(DOMAIN_OFFSET + 45, bag, "--rate", 2, "--wait-for", "/odom", "--wait-for", "/clock")
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 0, out
        time.sleep(0.3)
    finally:
        probe.close()
    want = [k * 1_000_000 for k in range(STEPS)]
    for t in ("/odom", "/clock", "/controller/internals"):
        assert [s for s, _ in probe.got[t]] == want, t        # all, in order, recorded stamps
    rx = probe.got["/odom"]
    span = rx[-1][1] - rx[0][1]
    expected = (STEPS - 1) * 1e-3 / 2
    assert 0.7 * expected <= span <= 1.3 * expected, (span, expected)
    assert "replay: published" in out


@pytest.mark.timeout(120)
def test_replay_topics_filter_and_loop(bag):
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    probe = Probe(DOMAIN_OFFSET + 46, {"/odom": Odometry, "/clock": Clock})
    try:
        p = replay(DOMAIN_OFFSET + 46, bag, "--rate", 4, "--loop", "--topics", "/odom", "--wait-for", "/odom")
        end = time.monotonic() + 60
        while len(probe.got["/odom"]) < int(1.5 * STEPS) and time.monotonic() < end and p.poll() is None:
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
        assert p.returncode == 0, out
        time.sleep(0.2)
    finally:
        probe.close()
    stamps = [s for s, _ in probe.got["/odom"]]
    assert len(stamps) >= int(1.5 * STEPS)
    assert stamps[:STEPS] == [k * 1_000_000 for k in range(STEPS)]
    assert stamps[STEPS] == 0                                   # second pass starts over
    # only /odom was replayed; the bag has /clock, so no clock is synthesized either
    assert probe.got["/clock"] == []


def test_replay_rejects_unknown_topic(bag):
    r = subprocess.run([sys.executable, "-m", "sim_node.bag.replay", str(bag), "--topics", "/nope"],
                       env=make_ros_env(DOMAIN_OFFSET + 46), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "/nope" in r.stderr
