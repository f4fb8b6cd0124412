"""Bags of SIL runs: record (rosbag2, MCAP storage), recover, read back, report, replay.

* :mod:`sim_node.bag.recorder` -- the ``recorder`` node/executable (raw CDR bytes
  straight into the bag; small, promptly flushed chunks so a SIGKILL loses at
  most ~0.25 s).
* :mod:`sim_node.bag.storage` -- the MCAP writer behind it (no ROS imports);
  chunk, data-section and summary CRC-32s are written.
* :mod:`sim_node.bag.integrity` -- checksum / metadata checks run before any
  read, and :class:`~sim_node.bag.integrity.BagError`, the one clear error of
  every bag reader.
* :mod:`sim_node.bag.recover` -- ``quadsil bag-recover BAG``: make a bag whose
  writer was killed readable again (like ``ros2 bag reindex``, plus repairing
  the MCAP file itself).
* :mod:`sim_node.bag.reader` -- bag -> runner-layout series, run configuration.
* :mod:`sim_node.bag.report` -- ``quadsil report``: doc/equations.md §15 metrics + plots.
* :mod:`sim_node.bag.replay` -- the ``replay`` executable / ``quadsil replay``.

Bag layout (rosbag2 version 9, storage ``mcap``)::

    BAG/metadata.yaml   rosbag2 metadata; custom_data holds quadsil.* keys
    BAG/BAG.mcap        one MCAP file: chunked (zstd), indexed, message
                        definitions (ros2msg) and RIHS01 hashes embedded

Topics (names as resolved in the run's namespace) and their time stamps (the
bag's log time of each message):

* ``/odom``, ``/rotor_speeds``, ``/controller/reference``,
  ``/controller/internals``: header.stamp (sim time t_k = k h);
* ``/vehicle/path``, ``/controller/reference_path`` (nav_msgs/Path; the
  reference path is latched, TRANSIENT_LOCAL, and so subscribed),
  ``/tf`` (where tf2_msgs exists): header.stamp (of the first transform);
  ``/vehicle/markers`` (MarkerArray): the first marker's header.stamp;
* ``/clock``: its ``clock`` field;
* ``/parameter_events``, ``/rosout``: their own ``stamp`` when it is on the
  time base of the data (sim time), otherwise (a node without use_sim_time;
  rosout, whose rcl stamps are always wall time) the current sim time = the
  latest data stamp the recorder has received (0 before the first);
* ``/quadsil/run_info`` (std_msgs/String, JSON: recorder settings plus the
  ``run_info`` parameter, e.g. controller, profile, duration_s),
  ``/quadsil/profile`` (std_msgs/String, the profile YAML text), both written
  once at start, and ``/quadsil/parameters`` (std_msgs/String, JSON
  ``{"node": ..., "parameters": {...}}``, one per node in ``param_nodes`` once
  its parameters could be read; later changes are on ``/parameter_events``):
  the current sim time, as any un-stamped message.  The same facts are in
  metadata.yaml ``custom_data`` (``quadsil.run_info``, ``quadsil.profile_yaml``,
  ``quadsil.profile_path``, ``quadsil.parameters``); the topics survive a
  killed recorder, and recovery rebuilds custom_data from them.

Time base rule: a stamp >= 1e17 ns (1973) counts as wall clock, below as sim
time; an auxiliary message on the other base than the data gets the current
data time instead (its own stamp stays inside the message).
"""

def _importable(package: str) -> bool:
    """A message package is there (``tf2_msgs``: a ROS 2 install, not the wheel-based venv;
    ``visualization_msgs``: optional for a pip install): the plant publishes what needs it."""
    import importlib.util

    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        return False


def _tf_importable() -> bool:
    """tf2_msgs is there: the plant publishes /tf."""
    return _importable("tf2_msgs")


#: Display topics (sim_node.rig.display, quad_rbf_ipid.reference_path), recorded by default (each only where
#: its message package is importable: the plant publishes it only then).
DISPLAY_TOPICS: tuple[str, ...] = (*(("vehicle/markers",) if _importable("visualization_msgs") else ()),
                                   "vehicle/path", "controller/reference_path",
                                   *(("/tf",) if _tf_importable() else ()))

#: Topics recorded by default (relative names resolve in the recorder's namespace).
DEFAULT_TOPICS: tuple[str, ...] = (
    "odom", "rotor_speeds", "controller/reference", "controller/internals", "plant/timing",
    *DISPLAY_TOPICS, "/clock", "/parameter_events", "/rosout",
)

#: Message types of the known topics (keyed by name without a leading slash).
KNOWN_TYPES: dict[str, str] = {
    "odom": "nav_msgs/msg/Odometry",
    "rotor_speeds": "sensor_msgs/msg/JointState",
    "controller/reference": "sensor_msgs/msg/JointState",
    "controller/internals": "sensor_msgs/msg/JointState",
    "plant/timing": "sensor_msgs/msg/JointState",
    "vehicle/markers": "visualization_msgs/msg/MarkerArray",
    "vehicle/path": "nav_msgs/msg/Path",
    "controller/reference_path": "nav_msgs/msg/Path",
    "tf": "tf2_msgs/msg/TFMessage",
    "clock": "rosgraph_msgs/msg/Clock",
    "parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "rosout": "rcl_interfaces/msg/Log",
    "quadsil/profile": "std_msgs/msg/String",
    "quadsil/parameters": "std_msgs/msg/String",
}

RUN_INFO_TOPIC = "/quadsil/run_info"
PROFILE_TOPIC = "/quadsil/profile"
PARAMETERS_TOPIC = "/quadsil/parameters"
#: metadata.yaml custom_data keys
CD_PROFILE_YAML = "quadsil.profile_yaml"
CD_PROFILE_PATH = "quadsil.profile_path"
CD_PARAMETERS = "quadsil.parameters"
CD_RUN_INFO = "quadsil.run_info"
CD_RECOVERED = "quadsil.recovered"
#: JSON {topic: samples missing between the first and last recorded (the gaps in the gate topic's stamps)}; absent: none
CD_LOST = "quadsil.lost_messages"


def msg_class(msgtype: str):
    """The ROS message class of ``pkg/msg/Type`` (or ``pkg/Type``; imports the package on first use)."""
    import importlib

    parts = msgtype.split("/")
    pkg, kind, name = parts if len(parts) == 3 else (parts[0], "msg", parts[-1])
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
