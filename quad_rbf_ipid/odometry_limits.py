"""Physical plausibility limits of a measured state (the controller node's odometry check).

Apart from :mod:`quad_rbf_ipid.messages` (which applies them when decoding) so that the parameter
schema can state their defaults without importing the message codecs.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OdometryLimits:
    """Physical plausibility of a measured state: a sample beyond these is malformed.

    Defaults lie far outside anything the rig flies, even while a run diverges
    (the plant stops at |position| > 100 m or |phi|, |theta| > pi/2; a
    diverging vehicle with a tiny inertia was seen at 1.7e3 rad/s), and far
    inside what breaks the arithmetic, so a finite but absurd sample (1e300 m)
    is skipped instead of being fed to the law.
    """

    position_m: float = 1.0e5            #: |x|, |y|, |z| [m]
    velocity_mps: float = 1.0e4          #: each body-frame linear velocity component [m/s]
    angular_velocity_radps: float = 1.0e4  #: each body rate p, q, r [rad/s]


DEFAULT_ODOMETRY_LIMITS = OdometryLimits()
