"""The Fast DDS transport of this package's node processes: UDP only, no shared memory (unless you say otherwise).

Why (doc/scheduling.md, "A new participant and the shared-memory transport"): Fast DDS 2.14.5 (the
ROS wheels' version) opens a peer's shared-memory port lazily, on the first send to it
(``SharedMemTransport::send -> push_discard -> find_port -> open_port``), and does so while holding the
participant-wide send lock (``RTPSParticipantImpl::sendSync`` locks ``m_send_resources_mutex_`` around
every transport's ``send``).  Opening an existing port runs ``Port::healthy_check()``, which sleeps
``port_wait_timeout_ms`` (= ``healthy_check_timeout_ms / 3`` = 333 ms with the defaults, taken from the
port's creator) whenever a listener of the port has not refreshed its liveness counter since the last
watchdog pass.  Each new participant (every ``ros2`` CLI call) makes every node send to it at once (the
initial ACKNACK of a reader matched to the newcomer's writers, on the participant's event thread), so
in about one 10 s realtime run of three with a ``ros2 param set`` every second a node's event thread
slept 333 ms inside that lock and the plant's ``publish`` (and the controller's) waited behind it.
A participant without a shared-memory transport never opens such a port: its sends are UDP datagrams.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` makes rmw_fastrtps (Jazzy) add a shared-memory transport
of its own, whatever the XML profile says (which is why ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` changed
nothing there).  So for LOCALHOST the node's process asks rmw for ``SYSTEM_DEFAULT`` (rmw then leaves
the participant to the profile) and the profile carries what LOCALHOST means: no multicast, unicast
discovery of 127.0.0.1 (and of ``ROS_STATIC_PEERS``), ``maxInitialPeersRange`` 32, as rmw sets it.

A profile of the user's own wins: ``FASTRTPS_DEFAULT_PROFILES_FILE`` (or Fast DDS 3's
``FASTDDS_DEFAULT_PROFILES_FILE``) set to anything but this package's own ``config/fastdds_*.xml``, or a
``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory (Fast DDS loads that one too); then nothing
here changes.  The rig's profile keeps ``config/fastdds_sil.xml``'s participant lease (2 s, announced
every 0.5 s).  Pure: no ROS imports; :func:`apply_node_transport` must run before ``rclpy.init``.

The profile's default data writer heartbeats every :data:`HEARTBEAT_PERIOD_S`.  Why: a VOLATILE
reliable writer removes each sample from its history once every reader has acknowledged it
(``DataWriterImpl::onWriterChangeReceivedByAll`` -> ``remove_change_g``), and readers acknowledge when
the writer sends a HEARTBEAT.  With Fast DDS's default period (3 s) the only heartbeats of a 1 kHz
writer were the piggybacked ones (``StatefulWriter::send_heartbeat_piggyback_nts_``: one each time the
bytes sent pass the socket's send buffer size), every ~0.55 s here, so each ACKNACK made the receiving
thread remove ~550 samples at once: ~1 ms in the thread that also delivers the loop's next sample.
In realtime runs that made one or two answers late every 0.55-0.61 s (the period moved with the number
of readers), about half of all late answers.  At 20 ms each acknowledgement removes ~20.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import MutableMapping
from xml.sax.saxutils import escape

#: the profile variables of Fast DDS 2.x (read by the wheels' 2.14) and 3.x
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: the file Fast DDS 2.x also loads from the working directory
CWD_PROFILE = "DEFAULT_FASTRTPS_PROFILES.xml"
#: this package's own profiles (``config/``), which ``quadsil run`` and the launch file set: not a user's
OWN_PROFILES = ("fastdds_sil.xml", "fastdds_recorder.xml")
#: participant lease and its announcement period [s] (as config/fastdds_sil.xml, which says why)
LEASE_S = 2.0
ANNOUNCE_S = 0.5
#: rmw_fastrtps's LOCALHOST setting: participants per host reached by unicast discovery
MAX_INITIAL_PEERS_RANGE = 32
#: UDP socket receive buffer asked for [bytes] (the kernel caps it at net.core.rmem_max).  The default
#: (net.core.rmem_default, 208 KiB here) overflowed on a burst such as a 5 MB parameter set: 2159 UDP
#: receive-buffer drops in three runs of test_nodes' parameter test, each dropped sample of a reliable
#: lockstep topic then waiting for a repair, once past the plant's 1 s command_timeout
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
#: the node's writers' HEARTBEAT period [s] (the module docstring says why; Fast DDS's default is 3 s)
HEARTBEAT_PERIOD_S = 0.02


@dataclass(frozen=True)
class NodeTransport:
    """What :func:`apply_node_transport` did: ``profile`` (the XML file set, or None when nothing was
    changed), ``reason`` (one line for the node's log)."""

    profile: str | None
    reason: str


def _seconds(s: float) -> str:
    sec = int(s)
    return f"<sec>{sec}</sec><nanosec>{int(round((s - sec) * 1e9))}</nanosec>"


def node_profile_xml(localhost: bool, static_peers: list[str] | tuple[str, ...] = ()) -> str:
    """The rig's Fast DDS profile (default participant profile): UDPv4 only, the 2 s lease; with
    ``localhost`` also rmw's LOCALHOST discovery (no multicast, unicast to 127.0.0.1 and ``static_peers``)."""
    peers = ""
    locators = ""
    if localhost:
        addresses = ["127.0.0.1", *[p for p in static_peers if p and p != "127.0.0.1"]]
        peers = "<initialPeersList>" + "".join(
            f"<locator><udpv4><address>{escape(a)}</address></udpv4></locator>" for a in addresses
        ) + "</initialPeersList>"
        # a unicast list without a multicast one: no multicast locator is made (what rmw's LOCALHOST does)
        locators = "<metatrafficUnicastLocatorList><locator><udpv4/></locator></metatrafficUnicastLocatorList>"
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by quad_rbf_ipid.dds_transport for this package's nodes: UDP only, no shared memory
     (doc/scheduling.md); set FASTRTPS_DEFAULT_PROFILES_FILE to a profile of your own to replace it -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>quad_rbf_ipid_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{MAX_INITIAL_PEERS_RANGE}</maxInitialPeersRange>
        <receiveBufferSize>{RECEIVE_BUFFER_BYTES}</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="quad_rbf_ipid_node" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>quad_rbf_ipid_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration>{_seconds(LEASE_S)}</leaseDuration>
            <leaseAnnouncement>{_seconds(ANNOUNCE_S)}</leaseAnnouncement>
          </discovery_config>
          {locators}
          {peers}
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="quad_rbf_ipid_writer" is_default_profile="true">
      <times><heartbeatPeriod>{_seconds(HEARTBEAT_PERIOD_S)}</heartbeatPeriod></times>
    </data_writer>
  </profiles>
</dds>
"""


def user_profile(env: MutableMapping[str, str], cwd: str | Path = ".") -> str | None:
    """The Fast DDS profile the user chose (a variable of :data:`PROFILE_VARIABLES` naming a file that is
    not one of :data:`OWN_PROFILES`, or ``DEFAULT_FASTRTPS_PROFILES.xml`` in ``cwd``), else None."""
    for var in PROFILE_VARIABLES:
        value = env.get(var, "").strip()
        if value and Path(value).name not in OWN_PROFILES:
            return value
    if env.get("SKIP_DEFAULT_XML_FILE", "") != "1" and (Path(cwd) / CWD_PROFILE).is_file():
        return str(Path(cwd) / CWD_PROFILE)
    return None


def discovery_range(env: MutableMapping[str, str]) -> str:
    """The discovery range rcl will take from ``env``: ROS_AUTOMATIC_DISCOVERY_RANGE, else LOCALHOST when
    the deprecated ROS_LOCALHOST_ONLY=1, else SUBNET (rcl's default)."""
    value = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper()
    if value:
        return value
    return "LOCALHOST" if env.get("ROS_LOCALHOST_ONLY", "").strip() == "1" else "SUBNET"


def _write_profile(text: str, folder: str | None = None) -> str:
    """``text`` in a file named for its content (every node of a run shares one; rewritten only if missing)."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    path = Path(folder or tempfile.gettempdir()) / f"quad_rbf_ipid-fastdds-{digest}.xml"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    return str(path)


def apply_node_transport(env: MutableMapping[str, str] | None = None, cwd: str | Path = ".",
                         folder: str | None = None) -> NodeTransport:
    """Give this process's DDS participant the rig's transport (UDP only) unless the user chose a profile.

    Changes ``env`` (default ``os.environ``; call before ``rclpy.init``): FASTRTPS_DEFAULT_PROFILES_FILE
    -> the written :func:`node_profile_xml`; for LOCALHOST discovery ROS_AUTOMATIC_DISCOVERY_RANGE ->
    SYSTEM_DEFAULT (the profile does what LOCALHOST does) and ROS_LOCALHOST_ONLY dropped.  Discovery
    OFF, or a profile of the user's (:func:`user_profile`): nothing changes.
    """
    env = os.environ if env is None else env
    mine = user_profile(env, cwd)
    if mine is not None:
        return NodeTransport(None, f"DDS transport: your Fast DDS profile {mine} (the rig's UDP-only profile "
                             "not applied: a new participant can then stall the loop ~333 ms, doc/scheduling.md)")
    rng = discovery_range(env)
    if rng == "OFF":
        return NodeTransport(None, "DDS transport: discovery OFF, Fast DDS defaults kept")
    localhost = rng == "LOCALHOST"
    peers = [p.strip() for p in env.get("ROS_STATIC_PEERS", "").split(";") if p.strip()] if localhost else []
    try:
        path = _write_profile(node_profile_xml(localhost, peers), folder)
    except OSError as exc:
        return NodeTransport(None, f"DDS transport: could not write the rig's Fast DDS profile ({exc}); "
                             "Fast DDS defaults kept (shared memory: a new participant can stall the loop)")
    env[PROFILE_VARIABLES[0]] = path
    if localhost:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        env.pop("ROS_LOCALHOST_ONLY", None)
    return NodeTransport(path, f"DDS transport: UDP only, no shared memory ({'localhost' if localhost else rng.lower()}"
                         f" discovery; profile {path}); set FASTRTPS_DEFAULT_PROFILES_FILE to use your own "
                         "(doc/scheduling.md)")
