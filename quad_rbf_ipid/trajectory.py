"""Reference trajectories (Eq. 41 spiral, plus hover, step and figure-eight): one class each.

Every reference returns, for a time t [s], the 12-tuple::

    (x, y, z, x_dot, y_dot, z_dot, x_dd, y_dd, z_dd, psi, psi_dot, psi_dd)

in m, m/s, m/s², rad, rad/s, rad/s², with analytic derivatives (doc/equations.md §6).

A trajectory is a frozen dataclass with a ``name`` and ``__call__(t) -> Ref``; its fields are
taken, by name, from the shared ``trajectory.*`` parameters (:data:`SHARED_PARAMETERS`: radius,
omega, decay, climb_rate, psi, center, step_time, step_size), so a new one is one class
(template: :mod:`quad_rbf_ipid.trajectory_template`).  ``trajectory.type`` names a registered
one (entry point group ``quad_rbf_ipid.trajectories``, as laws: :mod:`quad_rbf_ipid.plugins`)
or ``module:Class``.  ``KERNEL_CODE``: the compiled kernel's number for the built-in ones;
None (the default) runs headless on the pure-Python reference path, said once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from quad_rbf_ipid.plugins import Registry

Ref = tuple[float, float, float, float, float, float, float, float, float, float, float, float]

#: the built-in trajectories (the compiled kernel implements these)
TRAJECTORY_TYPES = ("spiral", "hover", "step", "figure_eight")
#: the ``trajectory.*`` parameters a trajectory's fields may take (ControllerParams.trajectory_*)
SHARED_PARAMETERS = ("radius", "omega", "decay", "climb_rate", "psi", "center", "step_time", "step_size")


@dataclass(frozen=True)
class Spiral:
    """Eq. 41: x = (1 - e^(-a t)) R sin(w t), y = (1 - e^(-a t)) R cos(w t), z = z0 + c t, psi = psi_r.

    radius R [m], omega w [rad/s], decay a [1/s], climb_rate c [m/s], psi [rad].
    """

    name: ClassVar[str] = "spiral"
    KERNEL_CODE: ClassVar[int | None] = 0

    radius: float = 1.0
    omega: float = 1.0
    decay: float = 0.5
    climb_rate: float = 0.1
    psi: float = 1.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, t: float) -> Ref:
        ex = math.exp(-self.decay * t)
        a = self.radius * (1.0 - ex)
        ad = self.radius * self.decay * ex
        add = -self.radius * self.decay * self.decay * ex
        w = self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        cx, cy, cz = self.center
        return (
            cx + a * s,
            cy + a * c,
            cz + self.climb_rate * t,
            ad * s + a * w * c,
            ad * c - a * w * s,
            self.climb_rate,
            add * s + 2.0 * ad * w * c - a * w * w * s,
            add * c - 2.0 * ad * w * s - a * w * w * c,
            0.0,
            self.psi, 0.0, 0.0,
        )


@dataclass(frozen=True)
class Hover:
    """Hold a fixed point ``center`` [m] and yaw ``psi`` [rad]."""

    name: ClassVar[str] = "hover"
    KERNEL_CODE: ClassVar[int | None] = 1

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    psi: float = 0.0

    def __call__(self, t: float) -> Ref:
        x, y, z = self.center
        return (x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.psi, 0.0, 0.0)


@dataclass(frozen=True)
class Step:
    """Hover at ``center``/``psi`` and jump by ``step_size`` = (dx, dy, dz, dpsi) at ``step_time`` [s]."""

    name: ClassVar[str] = "step"
    KERNEL_CODE: ClassVar[int | None] = 2

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    psi: float = 0.0
    step_time: float = 1.0
    step_size: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5)

    def __call__(self, t: float) -> Ref:
        x, y, z = self.center
        p = self.psi
        if t >= self.step_time:
            dx, dy, dz, dp = self.step_size
            x, y, z, p = x + dx, y + dy, z + dz, p + dp
        return (x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, p, 0.0, 0.0)


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate: x = R sin(w t), y = (R/2) sin(2 w t), z = z0 + c t, psi fixed."""

    name: ClassVar[str] = "figure_eight"
    KERNEL_CODE: ClassVar[int | None] = 3

    radius: float = 1.0
    omega: float = 1.0
    climb_rate: float = 0.0
    psi: float = 0.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, t: float) -> Ref:
        r, w = self.radius, self.omega
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        cx, cy, cz = self.center
        return (
            cx + r * s1,
            cy + 0.5 * r * s2,
            cz + self.climb_rate * t,
            r * w * c1,
            r * w * c2,
            self.climb_rate,
            -r * w * w * s1,
            -2.0 * r * w * w * s2,
            0.0,
            self.psi, 0.0, 0.0,
        )


class TrajectoryError(ValueError):
    """A trajectory name that does not resolve, or a class that is not a trajectory."""


def check_trajectory_class(cls: Any, what: str = "trajectory") -> None:
    """Raise :class:`TrajectoryError` unless ``cls`` is a dataclass with a ``name`` and ``__call__``
    whose fields are all shared ``trajectory.*`` parameters."""
    if not isinstance(cls, type) or not dataclasses.is_dataclass(cls):
        raise TrajectoryError(f"{what}: {cls!r} is not a dataclass (see quad_rbf_ipid.trajectory_template)")
    if not callable(getattr(cls, "__call__", None)) or not isinstance(getattr(cls, "name", None), str):
        raise TrajectoryError(f"{what}: {cls.__qualname__} needs a name and __call__(t) -> 12-tuple")
    unknown = [f.name for f in dataclasses.fields(cls) if f.name not in SHARED_PARAMETERS]
    if unknown:
        raise TrajectoryError(f"{what}: {cls.__qualname__} field(s) {', '.join(unknown)} are not trajectory.* "
                              f"parameters ({', '.join(SHARED_PARAMETERS)})")


TRAJECTORIES = Registry("trajectory", "quad_rbf_ipid.trajectories", {
    "spiral": "quad_rbf_ipid.trajectory:Spiral",
    "hover": "quad_rbf_ipid.trajectory:Hover",
    "step": "quad_rbf_ipid.trajectory:Step",
    "figure_eight": "quad_rbf_ipid.trajectory:FigureEight",
}, check_trajectory_class, TrajectoryError)


def kernel_code(kind: str) -> int | None:
    """The compiled kernel's number for trajectory ``kind``, or None (reference path)."""
    return getattr(TRAJECTORIES.resolve(kind), "KERNEL_CODE", None)


def make_reference(
    kind: str,
    *,
    radius: float = 1.0,
    omega: float = 1.0,
    decay: float = 0.5,
    climb_rate: float = 0.1,
    psi: float = 1.0,
    center: tuple[float, float, float] = (0.0, 0.0, 0.0),
    step_time: float = 1.0,
    step_size: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5),
):
    """Build the reference ``kind`` (``trajectory.type``) from the shared parameters its fields name."""
    shared = {"radius": radius, "omega": omega, "decay": decay, "climb_rate": climb_rate, "psi": psi,
              "center": tuple(float(v) for v in center), "step_time": step_time,
              "step_size": tuple(float(v) for v in step_size)}
    try:
        cls = TRAJECTORIES.resolve(kind)
    except TrajectoryError as exc:
        raise ValueError(f"unknown trajectory type {kind!r}: {exc}") from None
    return cls(**{f.name: shared[f.name] for f in dataclasses.fields(cls)})
