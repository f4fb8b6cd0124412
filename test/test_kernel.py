"""The compiled kernel (sim_node.experiments.kernel) held to the pure-Python reference (runner / variations).

Equality is asserted at 1e-9 on the state and the applied U at every step
(and on every other logged signal), for every law with a compiled step (the
five built-in variants, ``adrc``, ``px4_cascade``) × profile × trajectory
type and for the sweep's variations.  Runs are short (0.6–1 s of sim time)
to keep the suite quick; paper_literal diverges at ~0.8 s, so its cases also
check that both paths stop at the same sample with the same reason.
"""

import os
import subprocess
import sys
from pathlib import Path
from dataclasses import replace

import numpy as np
import pytest

from quad_rbf_ipid.laws.controller import updated
from sim_node.experiments import kernel as K
from sim_node.plant.config import load, plant_from_profile
from sim_node.experiments.runner import simulate as reference
from sim_node.experiments.variations import Variation, VariationSpec, draw_variation, simulate_variation
from quad_rbf_ipid.laws.controller import VARIANTS, Controller

pytestmark = [pytest.mark.timeout(300),
              pytest.mark.skipif(not K.kernel_available(), reason=f"kernel unavailable: {K._STATE['error']}")]

TOL = 1e-9
#: the peer baselines with a compiled step of their own (KERNEL_STEP "adrc", "px4_cascade")
PEER_LAWS = ("adrc", "px4_cascade")
COMPILED_LAWS = (*VARIANTS, *PEER_LAWS)
TRAJECTORIES = {
    "spiral": {},
    "hover": {"trajectory_center": (0.2, -0.1, 0.5), "trajectory_psi": 0.3},
    "step": {"trajectory_step_time": 0.3, "trajectory_step_size": (0.2, -0.2, 0.3, 0.4)},
    "figure_eight": {"trajectory_omega": 0.8, "trajectory_climb_rate": 0.05, "trajectory_psi": 0.5},
}


@pytest.fixture(scope="module")
def profiles():
    out = {}
    for name in ("paper", "paper_literal", "tuned"):
        prof = load(name)
        out[name] = (plant_from_profile(prof), prof.controller())
    return out


def assert_same(ref_series, k_series, *, keys=None):
    """Every logged signal (state and applied U first) equal at every step to TOL; same length, same keys
    (the law's declared signals under their names)."""
    assert ref_series["t"].shape == k_series["t"].shape
    if keys is None:
        assert set(ref_series) == set(k_series)
    for key in keys or ("state", "u", *[k for k in ref_series if k not in ("state", "u")]):
        a, b = np.asarray(ref_series[key]), np.asarray(k_series[key])
        assert a.shape == b.shape, key
        if a.size:
            diff = np.abs(a - b)
            step = int(np.unravel_index(np.argmax(diff), diff.shape)[0])
            assert np.max(diff) <= TOL, f"{key}: {np.max(diff):.3g} at step {step}"


@pytest.mark.parametrize("trajectory", list(TRAJECTORIES))
@pytest.mark.parametrize("profile", ["paper", "paper_literal", "tuned"])
@pytest.mark.parametrize("variant", COMPILED_LAWS)
def test_kernel_equals_reference(profiles, variant, profile, trajectory):
    plant, cp = profiles[profile]
    cp = replace(cp, variant=variant, trajectory_type=trajectory, **TRAJECTORIES[trajectory])
    steps = 1000 if profile == "paper_literal" else 600
    a = reference(plant, cp, steps=steps)
    b = K.simulate(plant, cp, steps=steps)
    assert_same(a.series, b.series)
    assert (a.diverged, a.divergence, a.divergence_time) == (b.diverged, b.divergence, b.divergence_time)
    assert a.metrics == b.metrics


def test_paper_literal_divergence_is_reached(profiles):
    plant, cp = profiles["paper_literal"]
    b = K.simulate(plant, cp, steps=1000)
    assert b.diverged and 0.5 < b.divergence_time < 1.0 and b.steps == round(b.divergence_time / plant.h)


OPTIONS = {
    "ipid_only": {"memory": "ipid_only"},
    "second_difference": {"accel_estimate": "position_second_difference"},
    "physical_rotors": {"physical_rotors": True},
    "centre_scale": {"rbf.center_scale": (0.5, 0.2, 0.2, 0.3), "rbf.width": (0.8, 0.3, 0.3, 0.5)},
}


@pytest.mark.parametrize("variant", ["proposed", "pid", "robust_unfiltered", *PEER_LAWS])
@pytest.mark.parametrize("option", list(OPTIONS))
def test_kernel_equals_reference_options(profiles, variant, option):
    plant, cp = profiles["paper"]
    cp = updated(cp, {"variant": variant, **OPTIONS[option]})
    a = reference(plant, cp, steps=500)
    b = K.simulate(plant, cp, steps=500)
    assert_same(a.series, b.series)


#: the peer laws' own options: ADRC without hover initialisation, other b0 and bandwidths; the PX4
#: cascade unfiltered (tau = 0), with rate feed-forward, vertical D, and a rate axis without I (ki = 0)
LAW_OPTIONS = {
    "adrc_no_hover_init": {"adrc.hover_init": False, "adrc.b0_scale": (0.7, 1.3, 0.8, 1.1),
                           "adrc.omega_c": (3.0, 15.0, 10.0, 6.0), "adrc.omega_o": (20.0, 90.0, 150.0, 50.0)},
    "px4_unfiltered_ff": {"px4_cascade.dterm_cutoff": 0.0, "px4_cascade.rate_ff": (0.1, 0.2, 0.05),
                          "px4_cascade.z_vel_d": 0.05, "px4_cascade.rate_i": (40.0, 0.0, 10.0)},
    "px4_tight_limits": {"px4_cascade.rate_int_lim": (0.01, 0.02, 0.005), "px4_cascade.z_int_lim": 0.05,
                         "px4_cascade.z_vel_i": 20.0, "px4_cascade.dterm_cutoff": 5.0},
}


@pytest.mark.parametrize("option", list(LAW_OPTIONS))
def test_kernel_equals_reference_law_options(profiles, option):
    plant, cp = profiles["paper"]
    values = LAW_OPTIONS[option]
    cp = replace(cp, variant=next(iter(values)).split(".")[0], law_params=values)
    a = reference(plant, cp, steps=1500)
    b = K.simulate(plant, cp, steps=1500)
    assert_same(a.series, b.series)
    assert a.metrics == b.metrics


@pytest.mark.parametrize("law", PEER_LAWS)
@pytest.mark.parametrize("samples", [1, 2, 3])
def test_peer_law_steps_keep_the_samples_formula(profiles, law, samples):
    """The compiled steps against the Python class with ``samples`` > 1 (a missed sample: never headless,
    so only here): the same U and the same law state every step, on a recorded closed-loop trajectory."""
    plant, cp = profiles["paper"]
    cp = replace(cp, variant=law)
    run = reference(plant, cp, steps=400)
    ctl = Controller(cp)
    py = ctl.law
    arr = K._alloc([K.Case(plant, cp)], 400, False)
    P, Z = arr["P"][0], arr["Z"][0]
    ur, sig = np.zeros(4), np.zeros(K.LAW_SIGNAL_WIDTH)
    h = cp.h
    rng = np.random.default_rng(samples)
    s = run.series
    for k in range(0, 400, samples):
        st = s["state"][k]
        xd, xd1, xd2, e = s["x_d"][k], s["x_d_dot"][k], s["x_d_dd"][k], s["e"][k]
        u_prev = s["u"][k - 1] + rng.normal(0.0, 0.01, 4) if k else np.zeros(4)
        Z[K.ZUP:K.ZUP + 4] = u_prev
        want = py.step(k * h, tuple(st), tuple(xd), tuple(xd1), tuple(xd2), tuple(e), tuple(s["e_dot"][k]),
                       tuple(u_prev), samples)
        if law == "adrc":
            K._adrc_step(P, Z, k, h, samples, st[2:6].copy(), st[8:12].copy(), xd, xd1, xd2, ur, sig)
            state = Z[K.ZESO1:K.ZESO1 + 12]
        else:
            K._px4_step(P, Z, k, h, samples, st, e, xd1, xd2, ur, sig)
            state = Z[K.ZPACC:K.ZPACC + 12]          # ∫e, previous rate, filtered D (contiguous)
        assert np.max(np.abs(np.asarray(want) - ur)) <= TOL, k
        assert np.max(np.abs(np.asarray(py.signal_values()) - sig[:len(py.signal_values())])) <= TOL, k
        if law == "adrc":
            assert np.max(np.abs(np.asarray(py.eso_y + py.eso_v + py.eso_f) - state)) <= TOL, k
        else:
            assert np.max(np.abs(np.asarray(py._acc + py._rate1 + py._drate) - state)) <= TOL, k


def test_attitude_disturbance_as_torque(profiles):
    plant, cp = profiles["paper"]
    plant = replace(plant, disturbance=replace(plant.disturbance, attitude_as_torque=True, phase=(0.1,) * 6))
    a = reference(plant, cp, steps=400)
    b = K.simulate(plant, cp, steps=400)
    assert_same(a.series, b.series)


VARIATIONS = {
    "mass_inertia": Variation(mass_scale=1.25, inertia_scale=(0.8, 1.2, 0.9)),
    "disturbance": Variation(disturbance_scale=1.7),
    "noise": Variation(noise_std=(0.002,) * 3 + (0.001,) * 3 + (0.003,) * 3 + (0.002,) * 3, noise_seed=1234),
    "delay1": Variation(delay_steps=1),
    "delay2": Variation(delay_steps=2),
    "initial": Variation(initial_offset=(0.05, -0.08, 0.1, 0.03, -0.02, 0.1) + (0.0,) * 6),
}


@pytest.mark.parametrize("variant", ["proposed", "pid", *PEER_LAWS])
@pytest.mark.parametrize("name", list(VARIATIONS))
def test_kernel_equals_reference_variations(profiles, variant, name):
    plant, cp = profiles["paper"]
    cp = replace(cp, variant=variant)
    v = VARIATIONS[name]
    steps = 2100 if name == "noise" else 600      # noise: across two block boundaries of the random stream
    a = simulate_variation(plant, cp, v, steps=steps)
    b = K.simulate(plant, cp, v, steps=steps)
    assert_same(a.series, b.series)
    assert a.metrics == b.metrics


@pytest.mark.parametrize("variant", ["proposed", *PEER_LAWS])
@pytest.mark.parametrize("memory", ["total", "ipid_only"])
def test_applied_feedback_under_delay(profiles, variant, memory):
    """tde_feedback applied: u(t-h) is what the plant applied (the I-PID's TDE and ADRC's ESO read it);
    the ipid_only memory belongs to the I-PID family alone."""
    plant, cp = profiles["paper"]
    cp = replace(cp, variant=variant, tde_feedback="applied", memory=memory)
    v = Variation(delay_steps=2)
    a = simulate_variation(plant, cp, v, steps=600)
    b = K.simulate(plant, cp, v, steps=600)
    assert_same(a.series, b.series)


@pytest.fixture(scope="module")
def sweep_cases(profiles):
    plant, cp = profiles["paper"]
    spec = VariationSpec()
    cases = []
    for i in range(6):
        for variant in ("proposed", "pid", *PEER_LAWS):
            cases.append(K.Case(plant, replace(cp, variant=variant), draw_variation(spec, 5, i)))
    return cases


@pytest.mark.slow
def test_batch_equals_reference_on_sweep_draws(sweep_cases):
    """simulate_many (prange over runs) against simulate_variation run by run, series and metrics."""
    steps = 3100                 # past t = 3 s: the "after 3 s" metrics are exercised too
    res = K.simulate_many(sweep_cases, steps=steps, record=True)
    for c, b in zip(sweep_cases, res):
        a = simulate_variation(c.plant, c.cparams, c.variation, steps=steps)
        assert_same(a.series, b.series)
        assert (a.diverged, a.divergence, a.divergence_time, a.steps) == (
            b.diverged, b.divergence, b.divergence_time, b.steps)
        # streamed metrics: same definitions, summed in another order (rounding only)
        for ax, m in a.metrics["axes"].items():
            for key, val in m.items():
                got = b.metrics["axes"][ax][key]
                assert (val is None) == (got is None), (ax, key)
                if val is not None:
                    assert got == pytest.approx(val, rel=1e-9, abs=1e-12), (ax, key)
        assert b.metrics["psi_overshoot_pct"] == pytest.approx(a.metrics["psi_overshoot_pct"], rel=1e-9, abs=1e-12)
        for key in ("control_effort", "chattering"):
            for inp, val in a.metrics[key].items():
                got = b.metrics[key][inp]
                assert (val is None) == (got is None), (key, inp)
                if val is not None:
                    assert got == pytest.approx(val, rel=1e-9, abs=1e-12), (key, inp)


def test_batch_divergence_and_neighbours(profiles, sweep_cases):
    plant_l, cp_l = profiles["paper_literal"]
    cases = sweep_cases[:4] + [K.Case(plant_l, cp_l)]
    together = K.simulate_many(cases, steps=1000)
    alone = [K.simulate_many([c], steps=1000)[0] for c in cases]
    serial = K.simulate_many(cases, steps=1000, parallel=False)
    for x, y, s in zip(together, alone, serial):
        assert x.metrics == y.metrics == s.metrics
    lit = together[-1]
    ref = reference(plant_l, cp_l, steps=1000)
    assert lit.diverged and lit.divergence == ref.divergence and lit.divergence_time == ref.divergence_time
    assert lit.steps == ref.steps


def test_monitor_stops_runs_between_blocks(sweep_cases):
    for eng in ("kernel", "python"):
        calls = []

        def monitor(r, k, ss, ss_after):
            calls.append((r, k))
            assert ss.shape == ss_after.shape == (6,) and np.all(ss > 0) and np.all(ss_after == 0)
            return r == 0

        res = K.simulate_many(sweep_cases[:2], steps=2500, monitor=monitor, engine_name=eng)
        assert calls == [(0, 1000), (1, 1000), (1, 2000)], eng
        assert res[0].stopped == 1000 and res[0].steps == 1000 and res[0].metrics["stopped"] == 1000
        assert res[1].stopped is None and res[1].steps == 2500


def test_python_engine_is_the_reference(sweep_cases):
    c = sweep_cases[0]
    (r,) = K.simulate_many([c], steps=300, engine_name="python", record=True)
    a = simulate_variation(c.plant, c.cparams, c.variation, steps=300)
    assert np.array_equal(r.series["state"], a.series["state"])
    assert K.engine("python") == "python"
    with pytest.raises(ValueError):
        K.engine("fortran")


def _run_py(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240,
                          env={**os.environ, **env})


@pytest.mark.dds
def test_forced_fallback_says_so_once():
    """QUADSIL_ENGINE=python: numba is not even imported; headless runs use the reference, said once."""
    code = ("import sys\nfrom sim_node.experiments import kernel as K\n"
            "from sim_node.plant.config import load, plant_from_profile\n"
            "p = load('paper')\nr = K.simulate(plant_from_profile(p), p.controller(), steps=50, engine_name='kernel')\n"
            "K.simulate(plant_from_profile(p), p.controller(), steps=50)\n"
            "print(K.engine(), 'numba' in sys.modules, r.steps)\n")
    out = _run_py(code, {"QUADSIL_ENGINE": "python"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["python", "False", "50"]
    # the explicit kernel request could not be met: said once, with the reason
    assert out.stderr.count("compiled kernel unavailable (ImportError: QUADSIL_ENGINE=python)") == 1
    broken = ("import sys\nsys.modules['numba'] = None\nfrom sim_node.experiments import kernel as K\n"
              "from sim_node.plant.config import load, plant_from_profile\np = load('paper')\n"
              "for _ in range(2):\n    K.simulate(plant_from_profile(p), p.controller(), steps=50)\n"
              "print(K.engine())\n")
    out = _run_py(broken, {"QUADSIL_ENGINE": "", "QUADSIL_KERNEL_AOT": "0"})     # no compiler, no build
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "python"
    assert out.stderr.count("compiled kernel unavailable") == 1


def test_cache_dir_for_a_read_only_install(tmp_path, monkeypatch):
    ro = tmp_path / "pkg"
    ro.mkdir()
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    env: dict[str, str] = {}
    K._cache_dir_fallback(ro, env, writable=lambda p: False)
    assert env["NUMBA_CACHE_DIR"] == str(tmp_path / "xdg" / "quad_rbf_ipid" / "numba")
    env = {}
    K._cache_dir_fallback(ro, env, writable=lambda p: True)
    assert "NUMBA_CACHE_DIR" not in env                   # in-tree cache (numba's default)
    env = {"NUMBA_CACHE_DIR": "/somewhere"}
    K._cache_dir_fallback(ro, env, writable=lambda p: False)
    assert env["NUMBA_CACHE_DIR"] == "/somewhere"          # the user's choice wins


def test_the_cache_of_every_compiled_function_depends_on_every_kernel_file(tmp_path):
    """numba checks a cached function against its own file only, but the loop calls the plant's and the
    laws' steps in other files: every dispatcher's cache is stamped with the hash of all the kernel's
    files, so an edit to any of them (here the plant's) recompiles the loop instead of loading stale code."""
    import shutil

    from sim_node.experiments.kernel import build

    assert K._jit_ready()
    stamp = build.source_hash()
    cached = [name for _, name, opts in build._COMPILED if opts.get("cache")]
    assert {"_run_block", "eq5_step", "_ipid_step", "advance_parallel"} <= set(cached)
    for name in cached:
        assert getattr(K, name)._cache._cache_file._source_stamp == stamp, name
    copy = tmp_path / "kernel"
    shutil.copytree(build.HERE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert build.source_hash(copy) == stamp
    with open(copy / "plant.py", "a") as f:
        f.write("\n# edited\n")
    assert build.source_hash(copy) != stamp


def test_memory_of_a_streamed_batch_is_per_run_not_per_sample():
    """Without record a run costs a few kB whatever its length (sweeps stream metrics); the only
    length-dependent arrays are the tables of Eq. 42 sines and of the reference, shared by all runs
    of a group."""
    prof = load("paper")
    plant, cp = plant_from_profile(prof), prof.controller()
    spec = VariationSpec()
    few = [K.Case(plant, cp, draw_variation(spec, 0, i)) for i in range(4)]
    many = [K.Case(plant, cp, draw_variation(spec, 0, i)) for i in range(260)]
    per_run = (K.state_bytes(many, steps=20000) - K.state_bytes(few, steps=20000)) / 256
    assert per_run < 8 * 1024                    # parameters, state, accumulators (noise is drawn in the kernel)
    shared = K.state_bytes(few, steps=20000) - 4 * per_run
    assert shared < 6e6                          # one call: 20000-sample tables (18 + 12 columns), one group
    nominal = [K.Case(plant, cp)] * 4
    assert K.state_bytes(nominal, steps=20000) < 6e6     # one call: 20000-sample tables (18 + 12 columns)
    assert K.state_bytes(nominal, steps=20000, record=True) > 4 * 20000 * 72 * 8


# -- randomised cases (formerly the numpy batch path's test) ----------------------------------

STEPS = 700


@pytest.fixture(scope="module")
def paper(profiles):
    return profiles["paper"]


def _random_cases(paper, seed):
    """A few randomised cases: varied plants, noise, delays, perturbed gains, several variants."""
    plant, cp = paper
    rng = np.random.default_rng(seed)
    spec = VariationSpec(delays=(0, 1, 2))
    cases = []
    variants = ["proposed", "pid", "ipid_rbf", "robust_unfiltered", "proposed", *PEER_LAWS]
    for i, var in enumerate(variants):
        f = rng.uniform(0.5, 2.0, 4)
        c = updated(cp, {
            "variant": var,
            "ipid.kp": tuple(float(x) for x in 40.0 * f), "ipid.kd": tuple(float(x) for x in 12.0 * f),
            "ipid.m_bar": tuple(float(m * 0.6 / 0.8) for m in cp.ipid.m_bar),
            "rbf.center_scale": tuple(float(x) for x in rng.uniform(0.05, 1.0, 4)),
            "rbf.width": tuple(float(x) for x in rng.uniform(0.1, 5.0, 4)),
            "pid.kp": tuple(float(x) for x in 8.0 * f), "robust.kappa": tuple(float(x) for x in rng.uniform(0, 1, 4))})
        if i == 4:
            c = replace(c, memory="ipid_only", accel_estimate="position_second_difference")
        if var == "adrc":
            wc = tuple(float(x) for x in np.array([4.0, 12.0, 12.0, 8.0]) * f)
            c = replace(c, law_params={"adrc.omega_c": wc, "adrc.omega_o": tuple(float(x) for x in
                                                                               rng.uniform(3.0, 12.0, 4) * wc),
                                       "adrc.b0_scale": tuple(float(x) for x in rng.uniform(0.6, 1.5, 4))})
        if var == "px4_cascade":
            c = replace(c, law_params={"px4_cascade.rate_p": tuple(float(x) for x in 30.0 * f[1:]),
                                       "px4_cascade.rate_d": tuple(float(x) for x in rng.uniform(0.0, 0.5, 3)),
                                       "px4_cascade.z_vel_p": float(4.0 * f[0]),
                                       "px4_cascade.dterm_cutoff": float(rng.uniform(5.0, 60.0))})
        cases.append(K.Case(plant, c, draw_variation(spec, seed, i)))
    return cases


@pytest.mark.parametrize("seed", [1, 2])
def test_batch_matches_reference_randomised(paper, seed):
    """Perturbed gains and RBF designs, several variants, sweep draws: the kernel batch vs the reference."""
    cases = _random_cases(paper, seed)
    batch = K.simulate_many(cases, steps=STEPS, record=True)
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


def test_noise_drawn_in_the_kernel_follows_the_reference_stream_across_chunks_and_blocks(profiles):
    """A noisy run draws its noise inside the kernel, NOISE_CHUNK rows at a time; with a monitor the run is
    also cut into BLOCK windows that do not fall on chunk boundaries (1000 vs 256).  Either way every
    sample reads the reference stream's row (the reference draws 1000-row blocks), and the run's own
    Generator ends where the reference's would after the samples drawn."""
    assert K.BLOCK % K.NOISE_CHUNK != 0            # the windows really cut chunks
    plant, cp = profiles["tuned"]                  # (the paper's gains diverge under this noise at 0.3 s)
    v = VARIATIONS["noise"]
    steps = 2100
    a = simulate_variation(plant, cp, v, steps=steps)
    seen = []
    b = K.simulate_many([K.Case(plant, cp, v)], steps=steps, record=True,
                        monitor=lambda r, k, ss, ssa: seen.append(k) and False)[0]
    assert seen == [1000, 2000] and not a.diverged and b.steps == steps
    assert_same(a.series, b.series)
    c = K.simulate_many([K.Case(plant, cp, v)], steps=steps, record=True)[0]
    assert_same(a.series, c.series)


def test_runs_whose_tables_would_be_big_step_in_blocks_with_the_same_numbers(profiles, monkeypatch):
    """A call whose whole-run tables of sines and references would exceed TABLE_BYTES advances in BLOCK
    windows instead (memory stays bounded for long runs with many forcing groups): same series."""
    plant, cp = profiles["tuned"]
    case = K.Case(plant, cp, VARIATIONS["noise"])
    assert K._alloc([case], 2100, False)["SIN"].shape[1] == 2100
    a = K.simulate_many([case], steps=2100, record=True)[0]
    monkeypatch.setattr(K, "TABLE_BYTES", 1)
    assert K._alloc([case], 2100, False)["SIN"].shape[1] == K.BLOCK
    b = K.simulate_many([case], steps=2100, record=True)[0]
    assert a.steps == b.steps == 2100
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key], equal_nan=True), key


@pytest.mark.dds
def test_quadsil_sim_without_numba_prints_the_same_numbers_and_says_so_once(tmp_path):
    """`quadsil sim --compare`: kernel and the fallback (numba unimportable) print the same tables."""
    code = ("import sys\n{block}from sim_node.cli import main\n"
            "sys.exit(main(['sim', '--compare', '--duration', '0.4', '--out', sys.argv[1]]))\n")
    outs = {}
    for name, block in (("kernel", ""), ("fallback", "sys.modules['numba'] = None\n")):
        p = subprocess.run([sys.executable, "-c", code.format(block=block), str(tmp_path / name)],
                           capture_output=True, text=True, timeout=240,
                           env={**os.environ, "QUADSIL_ENGINE": "", "QUADSIL_KERNEL_AOT": "0"})
        assert p.returncode == 0, p.stderr
        outs[name] = p
    assert outs["kernel"].stdout == outs["fallback"].stdout
    assert "engine kernel" in outs["kernel"].stderr and "unavailable" not in outs["kernel"].stderr
    assert outs["fallback"].stderr.count("compiled kernel unavailable") == 1
    assert "engine python" in outs["fallback"].stderr
    for c in ("proposed", "pid"):
        assert (tmp_path / "kernel" / c / "metrics.json").read_text() == \
            (tmp_path / "fallback" / c / "metrics.json").read_text()


@pytest.fixture(scope="module")
def aot_module(tmp_path_factory):
    """The ahead-of-time build for this kernel source: the one `make venv` made (next to an installed
    kernel), else built here (~5-10 s; the suite imports the source tree, whose __pycache__ has none)."""
    from sim_node.experiments import kernel_aot

    mod = kernel_aot.load()
    if mod is None:
        where = tmp_path_factory.mktemp("aot")
        kernel_aot.build(where, quiet=True)
        mod = kernel_aot.load(where)
    assert mod is not None
    return mod


@pytest.mark.cli                           # the fixture may run the C compiler (a process)
@pytest.mark.parametrize("variant", ["proposed", "pid", "adrc", "px4_cascade"])
@pytest.mark.parametrize("trajectory", ["spiral", "step"])
@pytest.mark.parametrize("profile", ["tuned", "hummingbird"])
def test_the_ahead_of_time_build_equals_the_jit_kernel_bit_for_bit(profiles, aot_module, monkeypatch, variant,
                                                                   trajectory, profile):
    """The kernel_aot build is the same code through the same compiler for the same CPU: every recorded
    series of a run is identical to the JIT kernel's (and so to the reference at 1e-9, like the JIT
    kernel), on the Eq. 5 plant and on the rigid body (aerodynamics, motor lag: its libm calls, rounding)."""
    if profile in profiles:
        plant, cp = profiles[profile]
    else:
        prof = load(profile)
        plant, cp = plant_from_profile(prof), prof.controller()
    cp = replace(cp, variant=variant, trajectory_type=trajectory)
    monkeypatch.setitem(K._STATE, "aot", aot_module)
    monkeypatch.setitem(K._STATE, "jit", False)            # numba not loaded: the build serves one core
    assert K._serial() is aot_module.advance_serial
    a = K.simulate(plant, cp, steps=3000)
    monkeypatch.setitem(K._STATE, "jit", True)             # numba's kernel loaded: it serves, build or not
    assert K._jit_ready() and K._serial() is K.advance_serial
    b = K.simulate(plant, cp, steps=3000)
    assert a.series.keys() == b.series.keys()
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key], equal_nan=True), key
    assert_same(reference(plant, cp, steps=3000).series, a.series)


@pytest.mark.cli
def test_quadsil_sim_on_the_ahead_of_time_build_needs_no_numba(tmp_path, aot_module):
    """With the build there, `quadsil sim` runs compiled with numba unimportable, prints what the JIT
    kernel prints, and never imports numba."""
    code = ("import sys\n{block}from sim_node.cli import main\n"
            "rc = main(['sim', '--duration', '2', '--out', sys.argv[1]])\n"
            "print('numba imported:', sys.modules.get('numba') is not None)\nsys.exit(rc)\n")
    where = str(Path(aot_module.__file__).parent)
    outs = {}
    for name, block, env in (("aot", "sys.modules['numba'] = None\n", {"QUADSIL_KERNEL_AOT_DIR": where}),
                             ("jit", "", {"QUADSIL_KERNEL_AOT": "0"})):
        p = subprocess.run([sys.executable, "-c", code.format(block=block), str(tmp_path / name)],
                           capture_output=True, text=True, timeout=240,
                           env={**os.environ, "QUADSIL_ENGINE": "", **env})
        assert p.returncode == 0, p.stderr
        outs[name] = p
    assert "unavailable" not in outs["aot"].stderr and "engine kernel" in outs["aot"].stderr
    assert outs["aot"].stdout.replace("numba imported: False", "") == \
        outs["jit"].stdout.replace("numba imported: True", "")
    assert "numba imported: False" in outs["aot"].stdout
    assert (tmp_path / "aot" / "metrics.json").read_text() == (tmp_path / "jit" / "metrics.json").read_text()


@pytest.mark.cli
def test_a_build_for_another_kernel_source_is_never_loaded(aot_module, tmp_path, monkeypatch):
    """The build's file name carries a hash of the kernel's sources (every file of the package; and numpy,
    Python): edit any of them (here the plant's, which the loop calls) and the old build is ignored (numba's
    JIT serves) instead of running code that no longer matches."""
    import shutil

    from sim_node.experiments import kernel_aot

    where = Path(aot_module.__file__).parent
    assert kernel_aot.load(where) is not None
    edited = tmp_path / "kernel"
    shutil.copytree(kernel_aot._KERNEL, edited, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(kernel_aot, "_KERNEL", edited)
    assert kernel_aot.load(where) is not None                  # a copy is the same source
    with open(edited / "plant.py", "a") as f:
        f.write("\n# edited\n")
    assert kernel_aot.load(where) is None


@pytest.mark.cli
def test_a_build_for_another_cpu_is_never_loaded(aot_module, monkeypatch):
    """The build is compiled for this machine's CPU (as numba's JIT is) and its file name carries that CPU
    (model and instruction-set flags, kernel_aot.cpu_identity): a venv copied to a machine with another CPU,
    or one with a flag less, finds no build (numba's JIT serves) instead of running instructions that CPU
    may not have; without /proc/cpuinfo the build is for the generic architecture."""
    from sim_node.experiments import kernel_aot

    where = Path(aot_module.__file__).parent
    identity = kernel_aot.cpu_identity
    here = identity()
    assert kernel_aot.load(where) is not None
    if here:
        assert kernel_aot.target_cpu() == "host" and "flags=" in here
        head, _, rest = here.partition("flags=")
        flags, sep, tail = rest.partition(";")
        fewer = f"{head}flags={' '.join(flags.split()[:-1])}{sep}{tail}"           # the last flag left out
        assert fewer != here
        for other in (here.replace("model name=", "model name=Other "), fewer):
            monkeypatch.setattr(kernel_aot, "cpu_identity", lambda cpuinfo=None, o=other: o)
            assert kernel_aot.load(where) is None
        monkeypatch.setattr(kernel_aot, "cpu_identity", lambda cpuinfo=None: here)
        assert kernel_aot.load(where) is not None
    assert kernel_aot.target_cpu("") == ""
    text = ("processor\t: 0\nvendor_id\t: GenuineIntel\ncpu family\t: 6\nmodel\t\t: 85\n"
            "model name\t: Xeon\nflags\t\t: fpu sse2  avx2\n\nprocessor\t: 1\nflags\t\t: fpu\n")
    assert identity(text).startswith("vendor_id=GenuineIntel; cpu family=6; model=85; model name=Xeon; "
                                     "flags=fpu sse2 avx2;")
    assert identity("processor : 0\nmodel name : x\n") == ""


@pytest.mark.cli
@pytest.mark.parametrize("name", ["delay2", "initial", "mass_inertia"])
def test_the_ahead_of_time_build_under_the_sweeps_variations(profiles, aot_module, monkeypatch, name):
    """A single varied run takes the ahead-of-time build too (the delay FIFO, offsets, scaled plant):
    the reference's numbers at 1e-9."""
    plant, cp = profiles["paper"]
    monkeypatch.setitem(K._STATE, "aot", aot_module)
    monkeypatch.setitem(K._STATE, "jit", False)
    v = VARIATIONS[name]
    a = simulate_variation(plant, cp, v, steps=2100)
    b = K.simulate(plant, cp, v, steps=2100)
    assert K._serial() is aot_module.advance_serial
    assert_same(a.series, b.series)
    assert a.metrics == b.metrics


@pytest.mark.cli
def test_odometry_noise_runs_on_the_ahead_of_time_build_without_numba(profiles, aot_module, monkeypatch, capsys):
    """The noise is seeded and drawn by the kernel's own code (no numpy Generator object), so with only
    the ahead-of-time build (numba unusable) a noisy run still runs compiled, silently, with the
    reference's numbers; a quiet run in the same batch too."""
    plant, cp = profiles["paper"]
    monkeypatch.setitem(K._STATE, "aot", aot_module)
    monkeypatch.setitem(K._STATE, "jit", False)
    monkeypatch.setitem(K._STATE, "error", "ImportError: numba blocked")
    monkeypatch.setattr(K, "_TOLD", set())
    v = VARIATIONS["noise"]
    assert K._uncompiled([K.Case(plant, cp, v)]) == []
    assert K._entry(True, noisy=True) is aot_module.advance_serial_noisy          # no prange without numba: one core
    quiet, noisy = K.simulate_many([K.Case(plant, cp), K.Case(plant, cp, v)], steps=600, parallel=False,
                                   record=True)
    assert capsys.readouterr().err == ""
    assert_same(simulate_variation(plant, cp, v, steps=600).series, noisy.series)
    assert_same(reference(plant, cp, steps=600).series, quiet.series)


SEEDS = (0, 1, 2**32 - 1, 2**32, 2**63 - 2, 2**64 - 1, 1234)


def _numpy_state(bitgen) -> list[int]:
    st = bitgen.state["state"]
    return [st["state"] >> 64, st["state"] & (2**64 - 1), st["inc"] >> 64, st["inc"] & (2**64 - 1)]


def test_seed_streams_seeds_pcg64_as_numpys_default_rng():
    """seed_streams is numpy's SeedSequence(seed) -> PCG64 seeding: one- and two-word seeds, the edges of
    both, and the sweep's drawn seeds (draw_variation's noise_seed)."""
    assert K._jit_ready()
    drawn = [draw_variation(VariationSpec(), 0, i).noise_seed for i in range(200)]
    seeds = np.array([*SEEDS, *drawn], dtype=np.uint64)
    ST = np.zeros((seeds.size, 4), dtype=np.uint64)
    K.seed_streams(seeds, ST)
    for s, got in zip(seeds.tolist(), ST.tolist()):
        assert got == _numpy_state(np.random.PCG64(s)), s


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_fill_noise_draws_numpys_standard_normal_tail_and_wedges_included(seed):
    """fill_noise is Generator.standard_normal times std, number for number, in windows of any width,
    and leaves the PCG64 state where numpy's is after the same draws.  Over 2.4 M normals the ziggurat's
    rare branches run (wedge rejections, and the tail beyond r = 3.654..., where |x| > r)."""
    assert K._jit_ready()
    rows, std = 200_000, np.linspace(0.5, 2.0, 12)
    ST = np.zeros((1, 4), dtype=np.uint64)
    K.seed_streams(np.array([seed], dtype=np.uint64), ST)
    out = np.empty((rows, 12))
    for j0, j1 in ((0, 1), (1, 1000), (1000, 1256), (1256, rows)):
        K.fill_noise(ST[0], std, out, j0, j1)
    rng = np.random.default_rng(seed)
    want = rng.standard_normal((rows, 12)) * std
    assert np.array_equal(out, want)
    assert ST[0].tolist() == _numpy_state(rng.bit_generator)
    assert (np.abs(want / std) > K._ZIG_R).sum() > 50


def test_a_noise_seed_beyond_two_words_takes_the_reference_path_and_says_so(profiles, monkeypatch, capsys):
    """seed_streams takes seeds of one or two uint32 words; a bigger one (numpy takes any size) runs on the
    reference path, said once, with the reference's numbers."""
    plant, cp = profiles["tuned"]
    monkeypatch.setattr(K, "_TOLD", set())
    v = replace(VARIATIONS["noise"], noise_seed=2**64 + 7)
    assert K._uncompiled([K.Case(plant, cp), K.Case(plant, cp, v), K.Case(plant, cp, v)]) == [1, 2]
    assert capsys.readouterr().err.count("odometry noise seed outside [0, 2**64)") == 1
    b = K.simulate_many([K.Case(plant, cp, v)], steps=300, record=True)[0]
    assert_same(simulate_variation(plant, cp, v, steps=300).series, b.series)


def test_the_exp_the_compiled_kernel_calls_is_the_references():
    """_direct_libm binds numba's `exp` to glibc's core routine: the numbers of Python's math.exp (the
    reference's), bit for bit, over the RBF term's range, underflow and overflow included."""
    import math

    assert K._jit_ready()

    @K.numba.njit
    def exps(x, out):
        for i in range(x.size):
            out[i] = math.exp(x[i])

    x = np.concatenate([np.array(K._EXP_PROBES[:-2]), np.random.default_rng(3).uniform(-760.0, 715.0, 100_000)])
    out = np.empty_like(x)
    exps(x, out)
    want = []
    for v in x.tolist():
        try:
            want.append(math.exp(v))
        except OverflowError:
            want.append(math.inf)
    assert np.array_equal(out, np.array(want))
