"""Closed loop on the headless runner: doc/equations.md §17 facts, boundedness, divergence, determinism."""

from dataclasses import replace

import numpy as np
import pytest

from quad_rbf_ipid.laws.controller import VARIANTS
from sim_node.plant.config import load, plant_from_profile
from sim_node.experiments.runner import run_profile, simulate


@pytest.fixture(scope="module")
def paper():
    return load("paper")


def test_ipid_psi_step_overshoots_like_s2_16s_8(paper):
    """Bare I-PID error dynamics s² + 1.6 s + 8: 39.6 % overshoot for the 1 rad yaw step."""
    plant = plant_from_profile(paper)
    plant = replace(plant, disturbance=replace(plant.disturbance, scale=0.0), duration=8.0)
    r = simulate(plant, replace(paper.controller(), variant="ipid"))
    assert not r.diverged
    assert r.metrics["psi_overshoot_pct"] == pytest.approx(39.6, abs=1.0)


@pytest.fixture(scope="module")
def paper_runs():
    return {v: run_profile("paper", v) for v in VARIANTS}


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_stays_bounded_on_paper(paper_runs, variant):
    r = paper_runs[variant]
    assert not r.diverged, r.divergence
    assert r.steps == 20000
    s = r.series["state"]
    assert np.all(np.isfinite(s))
    assert np.max(np.abs(s[:, 3:5])) < 1.2          # roll/pitch stay well inside ±pi/2 (peaks ~0.9)
    assert np.max(np.abs(s[:, 0:2] - r.series["ref"][:, 0:2])) < 1.0
    assert np.max(np.abs(s[:, 2] - r.series["ref"][:, 2])) < 0.5


@pytest.mark.slow
def test_paper_spiral_tracking_figures(paper_runs):
    """The numbers a user relies on (doc/equations.md §17): z is tight for the TDE family,
    PID wins the attitude axes, the literal RBF design slows psi."""
    prop, pid, ipid = (paper_runs[v].metrics["axes"] for v in ("proposed", "pid", "ipid"))
    assert prop["z"]["rmse_after_3s"] < 0.01
    assert ipid["z"]["rmse_after_3s"] < 0.01
    assert pid["z"]["rmse_after_3s"] > 0.05                  # PID without TDE keeps a z offset
    assert ipid["psi"]["rmse_after_3s"] < 0.05
    assert prop["psi"]["rmse_after_3s"] > 0.3                # RBF memory of the initial error (doc/equations.md §17.7)
    assert pid["phi"]["rmse_after_3s"] < prop["phi"]["rmse_after_3s"]


@pytest.mark.slow
def test_robust_term_is_mostly_filtered_out(paper_runs):
    r = paper_runs["proposed"].series
    assert np.mean(r["eps_f"] == 0.0) > 0.95
    assert np.max(np.abs(r["eps"])) < 0.1


def test_paper_literal_is_detected_as_diverging():
    r = run_profile("paper_literal", "proposed")
    assert r.diverged
    assert r.metrics["diverged"] is True
    assert "theta" in r.divergence or "phi" in r.divergence
    assert 0.0 < r.divergence_time < 5.0
    assert r.steps == round(r.divergence_time / 0.001)        # everything up to the divergence kept
    assert np.all(np.isfinite(r.series["state"]))


def test_headless_runs_are_deterministic():
    a = run_profile("paper", "proposed", duration=3.0)
    b = run_profile("paper", "proposed", duration=3.0)
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k]), k
    assert a.metrics == b.metrics
