"""Where quadsil's runs pick a DDS domain (sim_node.rig.sil.pick_domain_id), and the suite's lanes."""

import pytest

from conftest import LANE_MODULE_SECONDS, REALTIME_MODULES, lane_of
from sim_node.rig import sil


def test_a_given_id_then_ros_domain_id_then_the_auto_range(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert sil.pick_domain_id(5) == 5 and sil.pick_domain_id() == 17
    monkeypatch.delenv("ROS_DOMAIN_ID")
    monkeypatch.delenv("QUADSIL_DOMAIN_RANGE", raising=False)
    assert all(100 <= sil.pick_domain_id() < 200 for _ in range(50))
    monkeypatch.setenv("QUADSIL_DOMAIN_RANGE", "216-232")
    assert {sil.pick_domain_id() for _ in range(400)} <= set(range(216, 232))


@pytest.mark.parametrize("text", ["200", "a-b", "20-10", "0-300", "-5-3"])
def test_a_bad_domain_range_is_refused_with_the_expected_form(monkeypatch, text):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.setenv("QUADSIL_DOMAIN_RANGE", text)
    with pytest.raises(ValueError, match="expected LO-HI"):
        sil.pick_domain_id()


def test_lanes_put_realtime_modules_first_lane_and_balance_the_rest():
    mods = sorted(LANE_MODULE_SECONDS) + ["test_new_module.py"]
    lanes = lane_of(mods)
    assert set(lanes) == set(mods) and all(lanes[m] == 0 for m in REALTIME_MODULES)
    load = [sum(LANE_MODULE_SECONDS.get(m, 5.0) for m in mods if lanes[m] == i) for i in (0, 1)]
    load[1] += 80.0                                   # lane 1 runs the pure tier first
    assert abs(load[0] - load[1]) < 15.0, load
