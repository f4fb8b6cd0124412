"""Every shipped law flies both real vehicles (issue 25 §3), and the vehicles were tuned fairly.

The tuned vehicle profiles (config/hummingbird_tuned.yaml, config/crazyflie_tuned.yaml: `quadsil tune` on
the vehicle with its own search-space file, doc/vehicles.md "Tuned profiles") must fly every registered
law for the whole 20 s spiral without diverging and with bounded tracking (a law whose yaw runs away for
ever is not divergence to the monitor, but it is not flying either).  The vehicle search-space files are
config/search_spaces.yaml with the size-dependent ranges rescaled to the vehicle, nothing else changed.
"""

from dataclasses import replace

import pytest

from quad_rbf_ipid.laws import registry
from sim_node.experiments import kernel as K
from sim_node.experiments.search_space import load_search_spaces
from sim_node.plant.config import load, plant_from_profile

from conftest import REPO

VEHICLES = ("hummingbird", "crazyflie")
#: "flies": whole-run RMSE per axis below these (m on x y z, rad on phi theta psi); the spiral has a 1 rad yaw
#: step and a 0.36 m initial offset, the untuned Crazyflie's RBF laws reach psi RMSE 250 rad
FLIES_RMSE = {"x": 0.3, "y": 0.3, "z": 0.3, "phi": 0.3, "theta": 0.3, "psi": 0.5}

#: the paper's nominal size the file's ranges are written for (config/search_spaces.yaml: 0.5 kg; 0.0023,
#: 0.0051 kg m^2) and each vehicle's (its plant section: mass, Ixx, Izz)
PAPER_SIZE = {"z": 0.5, "phi": 0.0023, "psi": 0.0051}
SCALED = ("m_bar_", "pid_")


def _fly(profile: str):
    prof = load(profile)
    plant, cp = plant_from_profile(prof), prof.controller()
    laws = tuple(registry.SOURCE_TREE_LAWS)          # the laws this package ships (setup.py registers the same)
    return laws, K.simulate_many([K.Case(plant, replace(cp, variant=v)) for v in laws])


@pytest.mark.skipif(not K.kernel_available(), reason="compiled kernel unavailable")
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_every_shipped_law_flies_the_tuned_vehicle_for_20_s(vehicle):
    laws, results = _fly(f"{vehicle}_tuned")
    assert {"proposed", "pid", "adrc", "px4_cascade"} <= set(laws)
    bad = {}
    for law, r in zip(laws, results):
        if r.diverged:
            bad[law] = f"diverged at {r.divergence_time} s: {r.divergence}"
            continue
        over = {a: round(r.metrics["axes"][a]["rmse"], 4) for a, lim in FLIES_RMSE.items()
                if not r.metrics["axes"][a]["rmse"] < lim}
        if over:
            bad[law] = f"RMSE over {FLIES_RMSE}: {over}"
    assert not bad, bad


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_vehicle_search_space_is_the_paper_space_rescaled(vehicle):
    base, base_settings = load_search_spaces(str(REPO / "config" / "search_spaces.yaml"))
    spaces, settings = load_search_spaces(str(REPO / "config" / f"search_spaces_{vehicle}.yaml"))
    assert settings.scales == base_settings.scales and settings.constraints == base_settings.constraints
    assert (settings.n_startup_trials, settings.batch, settings.prune) == \
        (base_settings.n_startup_trials, base_settings.batch, base_settings.prune)
    plant = plant_from_profile(load(vehicle))
    size = {"z": plant.params.m, "phi": plant.params.Ix, "psi": plant.params.Iz}
    assert set(spaces) == set(base)
    for name, space in base.items():
        theirs = {p.name: p for p in spaces[name].params}
        assert list(theirs) == [p.name for p in space.params]
        for p in space.params:
            q = theirs[p.name]
            f = 1.0
            if p.name.startswith(SCALED):
                group = {"z": "z", "att": "phi", "psi": "psi"}[p.name.rsplit("_", 1)[1]]
                f = size[group] / PAPER_SIZE[group]
            assert (q.param, q.axes, q.log) == (p.param, p.axes, p.log), p.name
            assert q.low == pytest.approx(p.low * f, rel=1e-3) and q.high == pytest.approx(p.high * f, rel=1e-3), \
                (vehicle, p.name, q.low, q.high, p.low * f, p.high * f)
