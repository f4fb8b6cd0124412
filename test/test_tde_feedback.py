"""TDE under loop delay (doc/equations.md §8 u(t-h), ``tde_feedback``), headless.

Eq. 29 pairs a_est, measured over [t-h, t], with u(t-h).  With the paper's
M_bar ~0.8 x nominal a loop delay of two samples makes the SPEC memory (the
law's own last output) unstable; feeding the input the plant really applied
over that interval keeps it stable for any delay.  The last test emulates what
a realtime loop sees over a network: jittered measurement delay, actuation
delay, dropped samples.
"""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid.laws.controller import Controller
from quad_rbf_ipid.laws.ipid import AccelerationEstimator
from quad_rbf_ipid.position_loop import PositionLoop
from sim_node.plant.config import load, plant_from_profile
from sim_node.experiments.runner import divergence_reason, simulate


@pytest.fixture(scope="module")
def paper():
    prof = load("paper")
    return prof, replace(plant_from_profile(prof), duration=3.0)


def _run(paper, feedback: str, delay: int):
    prof, plant = paper
    return simulate(plant, replace(prof.controller(), tde_feedback=feedback), delay_steps=delay)


@pytest.fixture(scope="module")
def nominal(paper):
    """The SPEC memory with no delay (the reference both tests compare with)."""
    return _run(paper, "command", 0)


def test_applied_feedback_is_the_spec_memory_when_nothing_is_delayed(paper, nominal):
    spec, fed = nominal, _run(paper, "applied", 0)
    for ax in METRIC_AXES:      # only the mixer round trip U -> w -> U differs (rounding)
        assert fed.metrics["axes"][ax]["rmse"] == pytest.approx(spec.metrics["axes"][ax]["rmse"], rel=1e-6)


def test_two_samples_of_delay_break_the_spec_memory_not_the_applied_feedback(paper, nominal):
    assert _run(paper, "command", 2).diverged          # doc/equations.md §8: no margin for a 2-sample delay
    for delay in (2, 5):
        r = _run(paper, "applied", delay)
        assert not r.diverged, delay
        for ax in ("phi", "theta", "psi"):
            assert r.metrics["axes"][ax]["rmse"] < 1.1 * nominal.metrics["axes"][ax]["rmse"], (delay, ax)


def test_acceleration_estimate_spans_missed_samples():
    est = AccelerationEstimator(1, "velocity_difference", h=0.001)
    est.step([0.0], [1.0])
    assert est.step([0.0], [1.006], samples=3)[0] == pytest.approx(2.0)     # 0.006 m/s over 3 ms


def test_position_loop_second_difference_on_a_non_uniform_grid():
    """theta_d = a(t)/g for a pure x-acceleration reference at rest; a quadratic a(t) has a constant
    theta_d_dd, which the differences must recover across gaps of 1-3 samples."""
    g, h = 9.81, 0.001
    loop = PositionLoop(kp=0.0, kd=0.0, g=g, h=h)
    state = (0.0,) * 12
    c0, c1, c2 = 0.01, 0.3, 4.0                            # theta_d(t) = c0 + c1 t + c2 t² (small angles)
    k = 0
    seen = []
    for gap in (1, 1, 2, 1, 3, 2, 1):
        k += gap
        t = k * h
        ref = (0.0,) * 6 + (g * (c0 + c1 * t + c2 * t * t), 0.0, 0.0) + (0.0,) * 3
        seen.append(loop.step(ref, state, samples=gap)[5])
    assert seen[2:] == pytest.approx([2 * c2] * (len(seen) - 2), rel=1e-6)


def _realtime_like(feedback: str, seconds: float = 3.0, seed: int = 1) -> str | None:
    """Plant and law at 1 kHz with what a realtime ROS loop sees: the newest measurement is
    2-3 samples old, a command lands 0-1 samples late (the newest one wins), 5 % of the
    measurements never arrive.  The law steps once per new measurement, like the realtime node:
    ``samples`` = periods since the last one and, with ``applied``, u(t-h) = the mean input the
    plant applied over them.  Returns the divergence reason or None."""
    prof = load("paper")
    plant = plant_from_profile(prof)
    dyn, ctl, h = plant.make_dynamics(), Controller(prof.controller()), plant.h
    rng = random.Random(seed)
    states, applied, pending = [], [], []
    w_hold, hold_k, arrived, last = (0.0,) * 4, -1, -1, None
    for k in range(int(seconds / h)):
        s = dyn.state
        why = divergence_reason(s)
        if why:
            return f"{why} at t = {k * h:.3f} s"
        states.append(s)
        km = k - 2 - (rng.random() < 0.1)
        if km > arrived and rng.random() >= 0.05:
            arrived = km
        if arrived >= 0 and (last is None or arrived > last):
            km = arrived
            gap = 1 if last is None else km - last
            u_prev = None
            if feedback == "applied" and km >= 1:
                seg = applied[km - gap:km]
                u_prev = tuple(sum(u[i] for u in seg) / len(seg) for i in range(4))
            pending.append((k + (rng.random() < 0.3), km, ctl.step(km * h, states[km], u_prev, gap)))
            last = km
        for p in [p for p in pending if p[0] <= k]:
            pending.remove(p)
            if p[1] > hold_k:
                hold_k, w_hold = p[1], p[2]
        uz, up, ut, us, om = mix.forward(plant.mixer, w_hold)
        applied.append((uz, up, ut, us))
        dyn.step((uz, up, ut, us), om)
    return None


def test_realtime_like_link_needs_the_applied_feedback():
    assert _realtime_like("command") is not None
    assert _realtime_like("applied") is None


def test_position_second_difference_estimate_on_a_non_uniform_grid():
    """``position_second_difference`` across missed samples: exact for a quadratic x(t)."""
    h, c2 = 0.001, 3.0
    est = AccelerationEstimator(1, "position_second_difference", h=h)
    k, seen = 0, []
    for gap in (1, 1, 2, 1, 3, 2):
        k += gap
        t = k * h
        seen.append(est.step([0.5 + 0.2 * t + c2 * t * t], [0.0], samples=gap)[0])
    assert seen[2:] == pytest.approx([2 * c2] * (len(seen) - 2), rel=1e-6)
