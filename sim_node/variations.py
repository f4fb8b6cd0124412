"""Plant and sensing variations for robustness runs (issue 6), and their run loop.

A :class:`Variation` describes one Monte Carlo case:

* ``mass_scale`` and ``inertia_scale`` (3, x y z): the *plant's* mass and
  inertia are multiplied; the controller keeps its nominal parameters (its
  M_bar, the PID's nominal mass) — the model-free claim under test;
* ``disturbance_scale``: multiplies the Eq. 42 sine amplitudes and constant
  offsets (the drag coefficient, a property of the airframe, is kept);
* ``noise_std`` (12): standard deviation of white Gaussian odometry noise
  added to every state entry *fed to the controller* (the plant, the
  divergence check and the metrics use the true state);
* ``delay_steps``: actuation delay; the rotor speeds computed at step k are
  applied over [t_{k+d}, t_{k+d+1}); before the first command arrives the
  rotors are at rest (w = 0);
* ``initial_offset`` (12): added to the profile's initial state.

:func:`simulate_variation` is the loop of :func:`sim_node.runner.simulate`
(SPEC §10) with the noise and delay hooks; with :data:`NOMINAL` it produces
the same series bit for bit (a test holds it to that).  Noise comes from a
``numpy`` Generator seeded with ``noise_seed``, drawn in blocks of
:data:`NOISE_BLOCK` samples, so the batch path (:mod:`sim_node.batch`)
reproduces the same numbers.

:class:`VariationSpec` + :func:`draw_variation` draw a case from a seeded
Generator per run index: run i's variation depends only on ``(seed, i)``.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid.laws.controller import Controller, ControllerParams
from sim_node.plant_config import PlantSetup
from sim_node.runner import RunResult, _jsonable, divergence_reason, metrics_from_series

#: Noise samples drawn per Generator call (both the single-run and the batch path).
NOISE_BLOCK = 1000

FACTORS = ("mass", "inertia", "disturbance", "noise", "delay", "initial")


@dataclass(frozen=True)
class Variation:
    """One robustness case (see the module docstring for the meaning of each field)."""

    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    disturbance_scale: float = 1.0
    noise_std: tuple[float, ...] = (0.0,) * 12
    noise_seed: int = 0
    delay_steps: int = 0
    initial_offset: tuple[float, ...] = (0.0,) * 12

    def __post_init__(self) -> None:
        if len(self.inertia_scale) != 3:
            raise ValueError("inertia_scale needs 3 values")
        if len(self.noise_std) != 12 or len(self.initial_offset) != 12:
            raise ValueError("noise_std and initial_offset need 12 values")
        if int(self.delay_steps) != self.delay_steps or self.delay_steps < 0:
            raise ValueError("delay_steps must be an integer >= 0")

    @property
    def has_noise(self) -> bool:
        return any(s != 0.0 for s in self.noise_std)

    def apply(self, plant: PlantSetup) -> PlantSetup:
        """The plant this variation describes (the controller is left alone)."""
        p = plant.params
        sx, sy, sz = self.inertia_scale
        params = replace(p, m=p.m * self.mass_scale, Ix=p.Ix * sx, Iy=p.Iy * sy, Iz=p.Iz * sz)
        d = plant.disturbance
        f = self.disturbance_scale
        dist = d if f == 1.0 else replace(
            d, amplitude=tuple(a * f for a in d.amplitude), offset=tuple(c * f for c in d.offset))
        init = tuple(a + b for a, b in zip(plant.initial_state, self.initial_offset))
        return replace(plant, params=params, disturbance=dist, initial_state=init)

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(asdict(self))


NOMINAL = Variation()


class NoiseStream:
    """White Gaussian odometry noise for one run: ``next()`` gives the 12 offsets of a sample."""

    def __init__(self, std: Sequence[float], seed: int, block: int = NOISE_BLOCK) -> None:
        self.std = np.asarray(std, dtype=float)
        self.rng = np.random.default_rng(seed)
        self.block = block
        self._buf = np.empty((0, 12))
        self._i = 0

    def next_block(self) -> np.ndarray:
        """The next ``block`` × 12 noise samples (standard normal times std)."""
        return self.rng.standard_normal((self.block, 12)) * self.std

    def next(self) -> tuple[float, ...]:
        if self._i >= self._buf.shape[0]:
            self._buf = self.next_block()
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return tuple(row.tolist())


# ---------------------------------------------------------------------------
# drawing variations
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class VariationSpec:
    """Ranges of a Monte Carlo sweep (every factor drawn for every run).

    ``mass``/``inertia``: relative half-range (0.3 = uniform in [0.7, 1.3]),
    inertia drawn per axis; ``disturbance``: scale uniform in the range;
    ``noise_std``: the largest odometry noise std per state entry, each run
    uses ``U(0, 1)`` times it; ``delays``: the actuation delays drawn from
    (uniformly); ``initial_offset``: half-ranges of uniform offsets.
    ``factors``: which factors are active; the draws of inactive ones are
    still made (and discarded) so enabling a factor never changes the others.
    """

    mass: float = 0.3
    inertia: float = 0.3
    disturbance: tuple[float, float] = (0.0, 2.0)
    #: position 1 mm, attitude 0.5 mrad, velocity 2 mm/s, rates 1 mrad/s (a good state estimate)
    noise_std: tuple[float, ...] = (0.001,) * 3 + (0.0005,) * 3 + (0.002,) * 3 + (0.001,) * 3
    delays: tuple[int, ...] = (0, 1, 2)
    #: x y z 0.1 m, phi theta 0.05 rad, psi 0.1 rad, rates 0
    initial_offset: tuple[float, ...] = (0.1, 0.1, 0.1, 0.05, 0.05, 0.1) + (0.0,) * 6
    factors: tuple[str, ...] = FACTORS

    def __post_init__(self) -> None:
        bad = [f for f in self.factors if f not in FACTORS]
        if bad:
            raise ValueError(f"unknown factor(s) {', '.join(bad)}; expected some of {', '.join(FACTORS)}")

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(asdict(self))


def run_rng(seed: int, index: int) -> np.random.Generator:
    """The Generator of run ``index`` of a sweep seeded with ``seed`` (depends on nothing else)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def draw_variation(spec: VariationSpec, seed: int, index: int) -> Variation:
    """Run ``index``'s variation: a function of ``(spec, seed, index)`` only."""
    rng = run_rng(seed, index)
    mass = float(rng.uniform(1.0 - spec.mass, 1.0 + spec.mass))
    inertia = tuple(float(v) for v in rng.uniform(1.0 - spec.inertia, 1.0 + spec.inertia, 3))
    dist = float(rng.uniform(*spec.disturbance))
    level = float(rng.uniform(0.0, 1.0))
    noise_seed = int(rng.integers(0, 2**63 - 1))
    delay = int(spec.delays[int(rng.integers(0, len(spec.delays)))])
    half = np.asarray(spec.initial_offset, dtype=float)
    offset = tuple(float(v) + 0.0 for v in rng.uniform(-1.0, 1.0, 12) * half)   # + 0.0: no -0.0
    on = set(spec.factors)
    return Variation(
        mass_scale=mass if "mass" in on else 1.0,
        inertia_scale=inertia if "inertia" in on else (1.0, 1.0, 1.0),
        disturbance_scale=dist if "disturbance" in on else 1.0,
        noise_std=tuple(level * s for s in spec.noise_std) if "noise" in on else (0.0,) * 12,
        noise_seed=noise_seed,
        delay_steps=delay if "delay" in on else 0,
        initial_offset=offset if "initial" in on else (0.0,) * 12,
    )


# ---------------------------------------------------------------------------
# the loop
# ---------------------------------------------------------------------------

#: ``monitor(k, cols) -> bool``: called every ``check_every`` samples with the
#: logged columns so far (lists, as in runner.simulate); True stops the run.
Monitor = Callable[[int, dict[str, list]], bool]


def simulate_variation(
    plant: PlantSetup,
    cparams: ControllerParams,
    variation: Variation | None = None,
    *,
    steps: int | None = None,
    controller_name: str = "",
    profile_name: str = "",
    monitor: Monitor | None = None,
    check_every: int = 1000,
) -> RunResult:
    """:func:`sim_node.runner.simulate` under ``variation`` (noise, delay, plant changes).

    The plant is ``variation.apply(plant)``; the controller sees the true
    state plus noise; its rotor speeds reach the plant ``delay_steps`` later.
    ``monitor`` may stop the run early (``metrics["stopped"]`` is then the
    sample count; the run is not marked diverged).
    """
    var = variation or NOMINAL
    plant = var.apply(plant)
    if abs(plant.h - cparams.h) > 1e-15:
        raise ValueError(f"plant step_size {plant.h} s differs from controller control_period {cparams.h} s")
    n = plant.steps if steps is None else int(steps)
    dyn = plant.make_dynamics()
    ctl = Controller(cparams)
    pmix = plant.mixer
    forward = mix.forward
    h = plant.h
    noise = NoiseStream(var.noise_std, var.noise_seed) if var.has_noise else None
    delay = int(var.delay_steps)
    fifo: deque = deque([(0.0, 0.0, 0.0, 0.0)] * delay)
    cols: dict[str, list] = {k: [] for k in (
        "state", "ref", "x_d", "x_d_dot", "x_d_dd", "e", "e_dot", "u", "u_raw", "rotor_speeds",
        "dH", "eps", "eps_f", "rho", "W")}
    ap = {k: v.append for k, v in cols.items()}
    a_state, a_ref, a_xd, a_xd1, a_xd2 = ap["state"], ap["ref"], ap["x_d"], ap["x_d_dot"], ap["x_d_dd"]
    a_e, a_ed, a_u, a_ur, a_w = ap["e"], ap["e_dot"], ap["u"], ap["u_raw"], ap["rotor_speeds"]
    a_dh, a_eps, a_epsf, a_rho, a_W = ap["dH"], ap["eps"], ap["eps_f"], ap["rho"], ap["W"]
    diverged, reason, t_div = False, None, None
    stopped = None
    t0 = time.perf_counter()
    for k in range(n):
        s = dyn.state
        t = k * h
        why = divergence_reason(s)
        if why is not None:
            diverged, reason, t_div = True, why, t
            break
        if monitor is not None and k and k % check_every == 0 and monitor(k, cols):
            stopped = k
            break
        if noise is None:
            w = ctl.step(t, s)
        else:
            nz = noise.next()
            w = ctl.step(t, tuple([a + b for a, b in zip(s, nz)]))
        a_state(s)
        a_ref(ctl.ref)
        a_xd(ctl.x_d)
        a_xd1(ctl.x_d_dot)
        a_xd2(ctl.x_d_dd)
        a_e(ctl.e)
        a_ed(ctl.e_dot)
        a_u(ctl.u)
        a_ur(ctl.u_raw)
        a_w(w)
        a_dh(ctl.dH)
        a_eps(ctl.eps)
        a_epsf(ctl.eps_f)
        a_rho(tuple(ctl.robust.rho))
        a_W([tuple(x) for x in ctl.rbf.W])
        if delay:
            fifo.append(w)
            w = fifo.popleft()
        uz, up, ut, us, om = forward(pmix, w)
        dyn.step((uz, up, ut, us), om)
    wall = time.perf_counter() - t0
    m = len(cparams.rbf_centers)
    k_done = len(cols["state"])
    series = {"t": np.arange(k_done, dtype=float) * h}
    shapes = {"state": 12, "ref": 12, "W": None}
    for key, rows in cols.items():
        width = shapes.get(key, 4)
        if key == "W":
            series[key] = np.asarray(rows, dtype=float).reshape(k_done, 4, m)
        else:
            series[key] = np.asarray(rows, dtype=float).reshape(k_done, width)
    metrics = metrics_from_series(
        series, h=h, controller=controller_name or cparams.variant, profile=profile_name,
        duration_s=n * h, diverged=diverged, divergence=(f"{reason} at t = {t_div:.3f} s" if diverged else None),
    )
    if stopped is not None:
        metrics["stopped"] = stopped
    if variation is not None:
        metrics["variation"] = var.to_dict()
    return RunResult(
        controller=controller_name or cparams.variant, profile=profile_name, h=h, steps_planned=n,
        series=series, metrics=metrics, diverged=diverged,
        divergence=reason, divergence_time=t_div, wall_s=wall,
        params={"controller": _jsonable(asdict(cparams)), "plant": _jsonable(asdict(plant)),
                "variation": var.to_dict()},
    )


def rmse_vector(metrics: dict[str, Any], key: str = "rmse") -> list[float | None]:
    """Per-axis ``key`` (x y z phi theta psi) of a metrics dict."""
    from quad_rbf_ipid import METRIC_AXES

    return [metrics["axes"][a][key] for a in METRIC_AXES]


def finite(x: float | None) -> bool:
    return x is not None and math.isfinite(x)


__all__ = [
    "FACTORS", "NOISE_BLOCK", "NOMINAL", "NoiseStream", "Variation", "VariationSpec",
    "draw_variation", "run_rng", "simulate_variation",
]
