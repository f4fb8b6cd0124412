"""Monte Carlo sweeps: seeded draws, reproducibility across workers and on Ray, outputs."""

import json
from dataclasses import replace

import numpy as np
import pytest

from sim_node.experiments.parallel import LocalBackend, SerialBackend, make_backend
from sim_node.plant.config import load, plant_from_profile
from sim_node.experiments.runner import simulate
from sim_node.experiments.sweep import SweepConfig, format_summary, run_sweep, summarize, write_sweep
from sim_node.experiments.variations import (
    FACTORS, NOMINAL, Variation, VariationSpec, draw_variation, simulate_variation,
)

pytestmark = pytest.mark.timeout(300)

STEPS = 700


@pytest.fixture(scope="module")
def paper():
    prof = load("paper")
    return plant_from_profile(prof), prof.controller()


# -- the variation loop (sim_node.experiments.variations) against the headless runner -------------------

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



# -- sweeps -----------------------------------------------------------------------------------

CFG = dict(profile="paper", runs=4, controllers=("proposed", "pid"), seed=11, duration=0.4)


@pytest.fixture(scope="module")
def serial_sweep():
    """``run_sweep`` of CFG on the serial backend, computed once per module (the tests only read it)."""
    return run_sweep(SweepConfig(**CFG), SerialBackend(), progress=False)


@pytest.mark.parametrize("bad", [{"mass_scale": 0.0}, {"mass_scale": -1.0}, {"mass_scale": float("nan")},
                                 {"mass_scale": float("inf")}, {"inertia_scale": (1.0, -0.5, 1.0)},
                                 {"inertia_scale": (1.0, float("nan"), 1.0)}])
def test_a_variation_that_scales_mass_or_inertia_to_no_vehicle_is_refused_when_made(bad):
    """A mass or inertia scale that is not finite and > 0 (no vehicle has such a mass) is refused when the
    variation is made, with the field named, before any plant or packing sees it (Eq. 5's 1/m divided by
    zero in the reference, and the kernel reported the run as diverged)."""
    field = next(iter(bad))
    with pytest.raises(ValueError, match=f"{field} must be"):
        Variation(**bad)


@pytest.mark.parametrize("half", [1.0, 1.5, -0.1, float("nan")])
def test_a_sweep_range_that_would_draw_such_scales_is_refused(half):
    """A mass or inertia half-range outside [0, 1) would draw scales <= 0: VariationSpec refuses it."""
    for name in ("mass", "inertia"):
        with pytest.raises(ValueError, match=f"{name} half-range must be in"):
            VariationSpec(**{name: half})


def test_draw_depends_only_on_seed_and_index():
    spec = VariationSpec()
    a = [draw_variation(spec, 3, i) for i in range(5)]
    b = [draw_variation(spec, 3, i) for i in reversed(range(5))][::-1]
    assert a == b
    assert len({v.mass_scale for v in a}) == 5
    assert draw_variation(spec, 4, 0) != a[0]
    for v in a:
        assert 0.7 <= v.mass_scale <= 1.3 and all(0.7 <= s <= 1.3 for s in v.inertia_scale)
        assert 0.0 <= v.disturbance_scale <= 2.0 and v.delay_steps in (0, 1, 2)
    # switching a factor off leaves the other draws alone
    only = VariationSpec(factors=("mass", "delay"))
    for i in range(5):
        v, w = draw_variation(only, 3, i), a[i]
        assert v.mass_scale == w.mass_scale and v.delay_steps == w.delay_steps
        assert v.inertia_scale == (1.0, 1.0, 1.0) and v.disturbance_scale == 1.0 and not v.has_noise
    with pytest.raises(ValueError):
        VariationSpec(factors=("mass", "wind"))
    assert set(FACTORS) == {"mass", "inertia", "disturbance", "noise", "delay", "initial"}


@pytest.mark.dds
def test_sweep_reproducible_one_vs_two_workers(tmp_path, serial_sweep):
    r1 = serial_sweep
    with LocalBackend(2) as be:
        r2 = run_sweep(SweepConfig(**CFG, chunk=1), be, progress=False)
    assert r1["runs"] == r2["runs"]
    assert r1["summary"] == r2["summary"]
    r3 = run_sweep(SweepConfig(**{**CFG, "seed": 12}), SerialBackend(), progress=False)
    assert r3["runs"] != r1["runs"]
    # reference path: same cases, same numbers up to summation order of the metrics
    r4 = run_sweep(SweepConfig(**CFG, engine="python"), SerialBackend(), progress=False)
    assert r1["config"]["engine"] == "kernel" and r4["config"]["engine"] == "python"
    for name in r1["runs"]:
        for a, b in zip(r1["runs"][name], r4["runs"][name]):
            assert a["diverged"] == b["diverged"]
            assert a["rmse"] == pytest.approx(b["rmse"], rel=1e-9)
    d = write_sweep(r1, tmp_path / "sw")
    for f in ("sweep.json", "summary.txt", "runs.csv", "boxplot.png"):
        assert (d / f).stat().st_size > 0
    assert (d / "boxplot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    back = json.loads((d / "sweep.json").read_text())
    assert back["runs"] == json.loads(json.dumps(r1["runs"]))
    text = format_summary(r1)
    assert "proposed" in text and "pid" in text and "p95" in text and "failures" in text


def test_summary_statistics():
    runs = {"a": [{"index": i, "rmse": [float(i + 1)] * 6, "rmse_after_3s": [None] * 6, "diverged": i == 3}
                  for i in range(4)]}
    s = summarize(runs)["a"]
    assert s["failures"] == 1 and s["failure_rate"] == 0.25
    assert s["axes"]["x"]["median"] == 2.0 and s["axes"]["x"]["n"] == 3
    assert s["axes"]["psi"]["p95"] == pytest.approx(2.9)


def test_sweep_cli(tmp_path, capsys):
    from sim_node.cli import main

    out = tmp_path / "cli"
    rc = main(["sweep", "--profile", "paper", "--runs", "2", "--duration", "0.2", "--workers", "1",
               "--out", str(out), "--quiet", "--no-plot", "--seed", "5"])
    assert rc == 0
    assert "median" in capsys.readouterr().out
    assert (out / "sweep.json").is_file() and not (out / "boxplot.png").exists()
    assert main(["sweep", "--runs", "2", "--controllers", "nope", "--out", str(out)]) == 2


@pytest.mark.dds
@pytest.mark.timeout(180)
def test_sweep_on_local_ray_matches_local(request):
    ray = pytest.importorskip("ray", reason="ray is an optional extra (requirements-ray.txt)")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        be = make_backend(ray_address="auto")
        assert be.name == "ray" and be.workers == 2
        r_ray = run_sweep(SweepConfig(**CFG, chunk=1), be, progress=False)
        be.close()                      # does not shut down an instance it did not start
        assert ray.is_initialized()
    finally:
        ray.shutdown()
    r_loc = request.getfixturevalue("serial_sweep")       # after the skip: not computed when ray is absent
    assert r_ray["runs"] == r_loc["runs"]
