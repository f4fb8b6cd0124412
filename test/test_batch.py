"""Batch path (sim_node.batch) and variation loop (sim_node.variations) against the headless runner."""

from dataclasses import replace

import numpy as np
import pytest

from sim_node.batch import Case, simulate_batch
from sim_node.plant_config import load, plant_from_profile
from sim_node.runner import simulate
from sim_node.variations import NOMINAL, Variation, VariationSpec, draw_variation, simulate_variation

pytestmark = pytest.mark.timeout(240)

STEPS = 700


@pytest.fixture(scope="module")
def paper():
    prof = load("paper")
    return plant_from_profile(prof), prof.controller()


@pytest.mark.parametrize("variant", ["proposed", "pid"])
def test_nominal_variation_reproduces_runner_exactly(paper, variant):
    plant, cp = paper
    cp = replace(cp, variant=variant)
    a = simulate(plant, cp, steps=STEPS)
    b = simulate_variation(plant, cp, NOMINAL, steps=STEPS)
    assert a.series.keys() == b.series.keys()
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k]), k
    assert a.metrics == {k: v for k, v in b.metrics.items() if k != "variation"}


def test_variation_changes_the_plant_not_the_controller(paper):
    plant, cp = paper
    v = Variation(mass_scale=1.2, inertia_scale=(0.8, 0.9, 1.1), disturbance_scale=0.5,
                  initial_offset=(0.1,) + (0.0,) * 11)
    p2 = v.apply(plant)
    assert p2.params.m == pytest.approx(0.6) and p2.params.Ix == pytest.approx(0.0023 * 0.8)
    assert p2.disturbance.amplitude[1] == pytest.approx(2.0) and p2.disturbance.offset[2] == pytest.approx(0.75)
    assert p2.disturbance.k_drag == plant.disturbance.k_drag
    assert p2.initial_state[0] == pytest.approx(plant.initial_state[0] + 0.1)


def test_delay_and_noise_hooks(paper):
    plant, cp = paper
    base = simulate_variation(plant, cp, NOMINAL, steps=300)
    d1 = simulate_variation(plant, cp, Variation(delay_steps=1), steps=300)
    # the command of step k reaches the plant one step later: step 1's state is the free fall from rest
    assert not np.array_equal(base.series["state"][1], d1.series["state"][1])
    assert d1.series["state"][1][8] == pytest.approx(-plant.params.g * plant.h, rel=0.2)
    v = Variation(noise_std=(0.01,) * 12, noise_seed=5)
    n1 = simulate_variation(plant, cp, v, steps=300)
    n2 = simulate_variation(plant, cp, v, steps=300)
    assert np.array_equal(n1.series["state"], n2.series["state"])          # seeded
    assert not np.array_equal(n1.series["e"], base.series["e"])            # controller saw noise


def _random_cases(paper, seed):
    """A few randomised cases: varied plants, noise, delays, perturbed gains, several variants."""
    plant, cp = paper
    rng = np.random.default_rng(seed)
    spec = VariationSpec(delays=(0, 1, 2))
    cases = []
    variants = ["proposed", "pid", "ipid_rbf", "robust_unfiltered", "proposed"]
    for i, var in enumerate(variants):
        f = rng.uniform(0.5, 2.0, 4)
        c = replace(cp, variant=var,
                    ipid_kp=tuple(float(x) for x in 40.0 * f), ipid_kd=tuple(float(x) for x in 12.0 * f),
                    m_bar=tuple(float(m * 0.6 / 0.8) for m in cp.m_bar),
                    rbf_center_scale=tuple(float(x) for x in rng.uniform(0.05, 1.0, 4)),
                    rbf_width=tuple(float(x) for x in rng.uniform(0.1, 5.0, 4)),
                    pid_kp=tuple(float(x) for x in 8.0 * f), kappa=tuple(float(x) for x in rng.uniform(0, 1, 4)))
        if i == 4:
            c = replace(c, memory="ipid_only", accel_estimate="position_second_difference")
        cases.append(Case(plant, c, draw_variation(spec, seed, i)))
    return cases


@pytest.mark.parametrize("seed", [1, 2])
def test_batch_matches_single_run(paper, seed):
    cases = _random_cases(paper, seed)
    batch = simulate_batch(cases, steps=STEPS, record=True)
    for c, b in zip(cases, batch):
        s = simulate_variation(c.plant, c.cparams, c.variation, steps=STEPS)
        assert b.diverged == s.diverged and b.steps == s.steps
        for k, a in s.series.items():
            assert a.shape == b.series[k].shape, k
            assert np.allclose(a, b.series[k], rtol=1e-9, atol=1e-9), (k, np.max(np.abs(a - b.series[k])))
        for ax, m in s.metrics["axes"].items():
            for key, v in m.items():
                w = b.metrics["axes"][ax][key]
                assert (v is None) == (w is None), (ax, key)
                if v is not None:
                    assert w == pytest.approx(v, rel=1e-9, abs=1e-12), (ax, key)
        for key in ("psi_overshoot_pct",):
            assert b.metrics[key] == pytest.approx(s.metrics[key], rel=1e-9, abs=1e-12)
        for name, v in s.metrics["control_effort"].items():
            assert b.metrics["control_effort"][name] == pytest.approx(v, rel=1e-9)


def test_batch_divergence_matches_runner():
    prof = load("paper_literal")            # M_bar = 0.02 on attitude: diverges (SPEC §6)
    plant, cp = plant_from_profile(prof), prof.controller()
    s = simulate(plant, cp, steps=3000)
    (b,) = simulate_batch([Case(plant, cp)], steps=3000)
    assert s.diverged and b.diverged
    assert b.divergence == s.divergence and b.divergence_time == s.divergence_time
    assert b.steps == s.steps
    assert b.metrics["axes"]["z"]["rmse"] == pytest.approx(s.metrics["axes"]["z"]["rmse"], rel=1e-9)


def test_batch_result_does_not_depend_on_its_neighbours(paper):
    cases = _random_cases(paper, 3)[:3]
    together = simulate_batch(cases, steps=400)
    alone = [simulate_batch([c], steps=400)[0] for c in cases]
    for a, b in zip(together, alone):
        assert a.metrics == b.metrics
