"""The nodes' DDS transport (quad_rbf_ipid.dds_transport): UDP only unless the user chose a Fast DDS profile.

Why it matters to a user: with shared memory, a ``ros2 param set`` (a new participant) during a realtime
run stalled the loop ~333 ms in about one run of three (doc/scheduling.md).  Pure tier: which profile and
discovery settings a node process gets from its environment.  DDS tier: a node started as ``ros2 run``
starts it maps no shared-memory segment and still answers a default (shared-memory, LOCALHOST) client,
and a user's own profile is left alone.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import REPO, start_module, stop_process, wait_for_text
from quad_rbf_ipid.dds_transport import apply_node_transport, discovery_range, node_profile_xml, user_profile

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
SIL_XML = REPO / "config" / "fastdds_sil.xml"
PAPER = str(REPO / "config" / "paper.yaml")


def _participant(path: str) -> ET.Element:
    root = ET.parse(path).getroot()
    parts = root.findall(".//d:participant", NS)
    assert len(parts) == 1 and parts[0].get("is_default_profile") == "true"
    return parts[0]


def _transport_types(path: str) -> list[str]:
    return [t.text for t in ET.parse(path).getroot().findall(".//d:transport_descriptor/d:type", NS)]


def _peers(part: ET.Element) -> list[str]:
    return [a.text for a in part.findall("./d:rtps/d:builtin/d:initialPeersList/d:locator/d:udpv4/d:address", NS)]


def _lease(path: str) -> tuple[str, ...]:
    part = _participant(path)
    dc = part.find("./d:rtps/d:builtin/d:discovery_config", NS)
    return tuple(dc.find(f"./d:{tag}/d:{f}", NS).text for tag in ("leaseDuration", "leaseAnnouncement")
                 for f in ("sec", "nanosec"))


def _heartbeat_s(path: str) -> float:
    """The default data writer profile's HEARTBEAT period [s]."""
    writers = ET.parse(path).getroot().findall(".//d:data_writer", NS)
    (w,) = [w for w in writers if w.get("is_default_profile") == "true"]
    hb = w.find("./d:times/d:heartbeatPeriod", NS)
    return int(hb.find("./d:sec", NS).text) + int(hb.find("./d:nanosec", NS).text) * 1e-9


def test_localhost_node_gets_udp_only_with_localhost_discovery(tmp_path):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": str(SIL_XML)}
    got = apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    path = env["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert got.profile == path and Path(path).parent == tmp_path and "UDP only" in got.reason
    assert _transport_types(path) == ["UDPv4"]                  # no SHM descriptor
    (rcv,) = ET.parse(path).getroot().findall(".//d:transport_descriptor/d:receiveBufferSize", NS)
    assert int(rcv.text) >= 4 * 1024 * 1024                     # a burst does not overflow the socket
    part = _participant(path)
    assert part.find("./d:rtps/d:useBuiltinTransports", NS).text == "false"   # no built-in SHM either
    # rmw would add its own SHM transport for LOCALHOST: the process asks for SYSTEM_DEFAULT instead and
    # the profile does LOCALHOST's discovery (unicast to 127.0.0.1, no multicast locator)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert _peers(part) == ["127.0.0.1"]
    builtin = part.find("./d:rtps/d:builtin", NS)
    assert builtin.find("./d:metatrafficUnicastLocatorList", NS) is not None
    assert builtin.find("./d:metatrafficMulticastLocatorList", NS) is None
    assert _lease(path) == _lease(str(SIL_XML))                 # quadsil's short lease kept
    assert _heartbeat_s(path) == 0.02       # acknowledgements often: a writer never frees ~550 samples at once


def test_static_peers_and_the_deprecated_localhost_only_are_honoured(tmp_path):
    env = {"ROS_LOCALHOST_ONLY": "1", "ROS_STATIC_PEERS": "192.168.1.7; robot.local"}
    assert discovery_range(env) == "LOCALHOST"
    apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    assert "ROS_LOCALHOST_ONLY" not in env and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert _peers(_participant(env["FASTRTPS_DEFAULT_PROFILES_FILE"])) == ["127.0.0.1", "192.168.1.7", "robot.local"]


def test_subnet_node_gets_udp_only_and_keeps_rmw_discovery(tmp_path):
    env: dict[str, str] = {}                                      # rcl's default: SUBNET
    apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    path = env["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert _transport_types(path) == ["UDPv4"]
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in env           # rmw's SUBNET (multicast, static peers) as is
    assert _peers(_participant(path)) == []
    assert _heartbeat_s(path) == 0.02


@pytest.mark.parametrize("var", ["FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"])
def test_a_users_own_profile_is_left_alone(tmp_path, var):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", var: str(tmp_path / "mine.xml")}
    before = dict(env)
    got = apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    assert env == before and got.profile is None and "mine.xml" in got.reason
    assert not list(tmp_path.glob("quad_rbf_ipid-fastdds-*"))


def test_a_profile_in_the_working_directory_is_the_users(tmp_path):
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<dds/>")
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert user_profile(env, tmp_path) is not None
    apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert user_profile({"SKIP_DEFAULT_XML_FILE": "1"}, tmp_path) is None   # Fast DDS skips it then


def test_discovery_off_is_left_alone(tmp_path):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    apply_node_transport(env, cwd=tmp_path, folder=str(tmp_path))
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}


def test_profile_file_is_shared_by_content(tmp_path):
    a, b = {}, {}
    apply_node_transport(a, cwd=tmp_path, folder=str(tmp_path))
    apply_node_transport(b, cwd=tmp_path, folder=str(tmp_path))
    assert a == b and len(list(tmp_path.glob("quad_rbf_ipid-fastdds-*.xml"))) == 1
    assert Path(a["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text() == node_profile_xml(False)


# -- a node process, as `ros2 run` starts it ------------------------------------------------------

def _shm_segments(pid: int) -> int:
    """Fast DDS shared-memory segments (/dev/shm/fastrtps_*) mapped by process ``pid``."""
    return sum("/dev/shm/fastrtps" in line for line in Path(f"/proc/{pid}/maps").read_text().splitlines())


def _controller_answers(ros_env: dict[str, str], tmp_path: Path, extra_env: dict[str, str]) -> tuple[str, int]:
    """Start the controller executable, get one parameter through its service from this process's
    participant (LOCALHOST, shared memory: what a ``ros2 param get`` is); its log and SHM segment count."""
    from test_nodes import ParamClient

    log = tmp_path / "controller.log"
    p = start_module("quad_rbf_ipid.controller_node", "--ros-args", "--params-file", PAPER,
                     env={**ros_env, **extra_env}, log=log)
    client = None
    try:
        wait_for_text(log, "controller ready")
        client = ParamClient(int(ros_env["ROS_DOMAIN_ID"]))
        client.wait_ready()
        assert client.get("mode") == ["lockstep"]
        return log.read_text(), _shm_segments(p.pid)
    finally:
        if client is not None:
            client.close()
        stop_process(p)


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_node_started_by_hand_uses_no_shared_memory_and_answers_a_cli_client(ros_env, tmp_path):
    text, shm = _controller_answers(ros_env, tmp_path, {})
    assert "DDS transport: UDP only" in text
    assert shm == 0


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_node_with_the_users_own_profile_keeps_fast_dds_defaults(ros_env, tmp_path):
    mine = tmp_path / "mine.xml"
    mine.write_text(SIL_XML.read_text())                         # a user's copy: not the rig's own file
    text, shm = _controller_answers(ros_env, tmp_path, {"FASTRTPS_DEFAULT_PROFILES_FILE": str(mine)})
    assert f"your Fast DDS profile {mine}" in text
    assert shm > 0                                                # rmw's LOCALHOST shared memory, as asked
