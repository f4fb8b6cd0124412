"""Which Fast DDS profile a participant of a run uses (``config/fastdds_sil.xml``, ``fastdds_recorder.xml``).

Kept apart from :mod:`sim_node.rig.sil` so that every ``quadsil`` command can set the nodes' DDS
settings for its own participants without importing the process orchestration.
"""

from __future__ import annotations

from pathlib import Path
from typing import MutableMapping


def fastdds_profile(name: str = "fastdds_sil.xml") -> str | None:
    """``config/NAME`` (source tree or installed share/), or None if neither exists.

    ``fastdds_sil.xml``: every participant of a run; ``fastdds_recorder.xml``: the recorder's
    (readers over UDP only, so a dead recorder cannot block the loop's writers; see the XML).
    """
    from quad_rbf_ipid.profile import config_dirs

    for d in config_dirs():
        p = Path(d) / name
        if p.is_file():
            return str(p)
    return None


def use_fastdds_profile(env: MutableMapping[str, str]) -> None:
    """Point ``env`` at :func:`fastdds_profile` unless FASTRTPS_DEFAULT_PROFILES_FILE is set already.

    The short DDS participant lease keeps a SIGKILLed peer from stalling the loop for 20 s (see the
    XML).  Set it for *every* participant of a run, this process's own included: a participant
    without it discovered the nodes' /clock writer late in 4 of 7 runs (test_bag_e2e), all with
    it in 8 of 8.  Fast DDS reads the variable when a process creates its first participant.
    """
    profile = fastdds_profile()
    if profile is not None:
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", profile)
