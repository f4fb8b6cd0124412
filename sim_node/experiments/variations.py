"""Plant and sensing variations for robustness runs, and their run loop.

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

:func:`simulate_variation` is the loop of :func:`sim_node.experiments.runner.simulate`
(doc/equations.md §13) with the noise and delay hooks; with :data:`NOMINAL` it produces
the same series bit for bit (a test holds it to that).  Noise comes from a
``numpy`` Generator seeded with ``noise_seed``, drawn in blocks of
:data:`NOISE_BLOCK` samples, so the compiled kernel (:mod:`sim_node.experiments.kernel`,
which draws the same blocks between its calls) reproduces the same numbers.

:class:`VariationSpec` + :func:`draw_variation` draw a case from a seeded
Generator per run index: run i's variation depends only on ``(seed, i)``.
"""

from __future__ import annotations

import math

from dataclasses import asdict, dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from quad_rbf_ipid.laws.controller import ControllerParams
from sim_node.plant.config import PlantSetup
from sim_node.experiments.runner import RunResult, jsonable, simulate

#: Noise samples drawn per Generator call (both the reference loop and the kernel).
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
        # a scale of the plant's mass or inertia makes a vehicle only when finite and > 0 (0 would divide by
        # zero in Eq. 5's and the rigid body's 1/m, NaN would fly a NaN plant)
        if not (math.isfinite(self.mass_scale) and self.mass_scale > 0.0):
            raise ValueError(f"mass_scale must be finite and > 0, got {self.mass_scale!r}")
        if not all(math.isfinite(v) and v > 0.0 for v in self.inertia_scale):
            raise ValueError(f"inertia_scale must be 3 finite values > 0, got {tuple(self.inertia_scale)!r}")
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
        rb = getattr(plant, "rigid_body", None)
        if rb is not None and (self.mass_scale != 1.0 or tuple(self.inertia_scale) != (1.0, 1.0, 1.0)):
            # the rigid body scaled alike: I_ij sqrt(s_i s_j) keeps the matrix symmetric positive definite
            rt = [math.sqrt(s) for s in self.inertia_scale]
            inertia = tuple(tuple(rb.inertia_kgm2[i][j] * (rt[i] * rt[j]) for j in range(3)) for i in range(3))
            rb = replace(rb, mass_kg=rb.mass_kg * self.mass_scale, inertia_kgm2=inertia)
            return replace(plant, params=params, disturbance=dist, initial_state=init, rigid_body=rb)
        return replace(plant, params=params, disturbance=dist, initial_state=init)

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON values (tuples as lists; flat fields, so no deep copy: a batch makes one per run)."""
        return {name: (list(v) if isinstance(v, tuple) else v) for name, v in vars(self).items()}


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
        for name in ("mass", "inertia"):       # a half-range of 1 or more would draw scales <= 0
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 1.0):
                raise ValueError(f"{name} half-range must be in [0, 1), got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        return jsonable(asdict(self))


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
    """:func:`sim_node.experiments.runner.simulate` under ``variation`` (noise, delay, plant changes).

    The plant is ``variation.apply(plant)``; the controller sees the true
    state plus noise; its rotor speeds reach the plant ``delay_steps`` later.
    ``monitor`` may stop the run early (``metrics["stopped"]`` is then the
    sample count; the run is not marked diverged).
    """
    var = variation or NOMINAL
    noise = NoiseStream(var.noise_std, var.noise_seed) if var.has_noise else None
    r = simulate(
        var.apply(plant), cparams, steps=steps, controller_name=controller_name, profile_name=profile_name,
        noise=noise.next if noise is not None else None, delay_steps=int(var.delay_steps),
        monitor=monitor, check_every=check_every,
    )
    if variation is not None:
        r.metrics["variation"] = var.to_dict()
    r.params["variation"] = var.to_dict()
    return r


def rmse_vector(metrics: dict[str, Any], key: str = "rmse") -> list[float | None]:
    """Per-axis ``key`` (x y z phi theta psi) of a metrics dict."""
    from quad_rbf_ipid import METRIC_AXES

    return [metrics["axes"][a][key] for a in METRIC_AXES]


__all__ = [
    "FACTORS", "NOISE_BLOCK", "NOMINAL", "NoiseStream", "Variation", "VariationSpec",
    "draw_variation", "run_rng", "simulate_variation",
]
