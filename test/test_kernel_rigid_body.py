"""The compiled kernel's rigid body (sim_node/experiments/kernel/rigid_body.py) held to the pure-Python
reference (sim_node.plant.rigid_body, sim_node.plant.wind, stepped by sim_node.experiments.runner).

As for Eq. 5 (test_kernel.py): every logged signal equal to 1e-9 at every step, for every law with a
compiled step, on both vehicle profiles, without wind, in a constant wind and in Dryden turbulence (the
kernel continues the reference's own random stream), with the sweep's variations, the applied-speed
feedback, ground contact, aerodynamics off, off-diagonal inertia and the Eq. 5 plant with an x-frame
mixer, and the odometry sensor (one odometry per plant step; at a rate of its own it takes the reference).
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest

from sim_node.experiments import kernel as K
from sim_node.experiments.runner import simulate as reference
from sim_node.experiments.variations import Variation, VariationSpec, draw_variation, simulate_variation
from sim_node.plant.config import load, plant_from_profile
from sim_node.plant.sensors import SensorParams
from sim_node.plant.wind import WindParams

from test_kernel import COMPILED_LAWS, PEER_LAWS, assert_same

pytestmark = [pytest.mark.timeout(300),
              pytest.mark.skipif(not K.kernel_available(), reason=f"kernel unavailable: {K._STATE['error']}")]

WINDS = {
    "none": WindParams(),
    "constant": WindParams(type="constant", velocity=(2.0, -1.0, 0.3)),
    "dryden": WindParams(type="dryden", velocity=(3.0, 1.0, 0.0), w20=8.0, seed=7),
}


@pytest.fixture(scope="module")
def vehicles():
    out = {}
    for name in ("hummingbird", "crazyflie"):
        prof = load(name)
        out[name] = (plant_from_profile(prof), prof.controller())
    return out


@pytest.mark.parametrize("wind", list(WINDS))
@pytest.mark.parametrize("vehicle", ["hummingbird", "crazyflie"])
@pytest.mark.parametrize("variant", COMPILED_LAWS)
def test_rigid_body_kernel_equals_reference(vehicles, variant, vehicle, wind):
    plant, cp = vehicles[vehicle]
    assert plant.model == "rigid_body" and cp.mixer_frame == "x"
    plant = replace(plant, wind=WINDS[wind])
    cp = replace(cp, variant=variant)
    a = reference(plant, cp, steps=1200)
    b = K.simulate(plant, cp, steps=1200)
    assert b.params["engine"] == "kernel"
    assert_same(a.series, b.series)
    assert (a.diverged, a.divergence, a.steps) == (b.diverged, b.divergence, b.steps)


@pytest.mark.parametrize("variant", ["proposed", "pid", *PEER_LAWS])
def test_rigid_body_under_the_sweeps_variations_in_one_batch(vehicles, variant):
    """A batch of varied runs (mass, inertia, delay, odometry noise, initial offsets; Dryden wind with a
    seed per run) on the parallel kernel: each run the reference's numbers."""
    plant, cp = vehicles["hummingbird"]
    cp = replace(cp, variant=variant)
    spec = VariationSpec()
    cases = [K.Case(replace(plant, wind=replace(WINDS["dryden"], seed=100 + i)), cp, draw_variation(spec, 4, i))
             for i in range(6)]
    assert any(c.variation.has_noise for c in cases) and any(c.variation.delay_steps for c in cases)
    batch = K.simulate_many(cases, steps=1500, record=True, parallel=True)
    for c, b in zip(cases, batch):
        a = simulate_variation(c.plant, c.cparams, c.variation, steps=1500)
        assert_same(a.series, b.series)
        assert (a.diverged, a.steps) == (b.diverged, b.steps)


@pytest.mark.parametrize("variant", ["proposed", "adrc"])
def test_applied_feedback_reads_the_speeds_after_the_motor_lag(vehicles, variant):
    """tde_feedback applied on a rigid body: u(t-h) is what the controller's x-frame mixer makes of the
    actual rotor speeds (after the lag), as rotor_speeds/applied reports them; under a delay too."""
    plant, cp = vehicles["hummingbird"]
    cp = replace(cp, variant=variant, tde_feedback="applied")
    v = Variation(delay_steps=3)
    a = simulate_variation(plant, cp, v, steps=1500)
    b = K.simulate(plant, cp, v, steps=1500)
    assert_same(a.series, b.series)


@pytest.mark.parametrize("case", ["ground", "no_aero", "off_diagonal", "slow_down_motor", "rotor_gyro", "flapping"])
def test_rigid_body_options(vehicles, case):
    """The switches the profiles leave off: ground contact (a start on the ground), aerodynamics off,
    products of inertia, different up/down motor constants, Eq. 5's rotor gyroscopic term, the rotors'
    flapping moment (k_flap != 0; both profiles have 0, which the kernel skips)."""
    plant, cp = vehicles["hummingbird"]
    rb = plant.rigid_body
    if case == "ground":
        plant = replace(plant, initial_state=(0.0,) * 12, rigid_body=replace(rb, ground=True))
        cp = replace(cp, trajectory_type="step", trajectory_step_time=0.2, trajectory_step_size=(0.0, 0.0, 0.5, 0.0))
    elif case == "no_aero":
        plant = replace(plant, rigid_body=replace(rb, aero=False), wind=WINDS["constant"])
    elif case == "off_diagonal":
        (ix, _, _), (_, iy, _), (_, _, iz) = rb.inertia_kgm2
        plant = replace(plant, rigid_body=replace(rb, inertia_kgm2=((ix, 2e-4, -1e-4), (2e-4, iy, 3e-4),
                                                                    (-1e-4, 3e-4, iz))))
    elif case == "slow_down_motor":
        plant = replace(plant, rigid_body=replace(rb, tau_m_up_s=0.02, tau_m_down_s=0.05))
    elif case == "flapping":
        plant = replace(plant, rigid_body=replace(rb, k_flap=2e-6), wind=WINDS["constant"])
    else:
        plant = replace(plant, rigid_body=replace(rb, rotor_inertia_kgm2=3e-5))
    a = reference(plant, cp, steps=1500)
    b = K.simulate(plant, cp, steps=1500)
    assert_same(a.series, b.series)
    if case == "ground":
        assert np.min(a.series["state"][:50, 2]) == 0.0          # it did sit on the ground


def test_the_eq5_plant_with_an_x_frame_mixer(vehicles):
    """The paper's Eq. 5 on a vehicle profile's numbers (the ladder's first rung): the plant's forward mixer
    and the controller's inverse mixer in RotorPy's x layout."""
    plant, cp = vehicles["hummingbird"]
    from quad_rbf_ipid.mixer import MixerParams
    from sim_node.plant.dynamics import PlantParams

    rb = plant.rigid_body
    eq5 = replace(plant, model="eq5", rigid_body=None,
                  params=PlantParams(m=rb.mass_kg, Ix=rb.inertia_kgm2[0][0], Iy=rb.inertia_kgm2[1][1],
                                     Iz=rb.inertia_kgm2[2][2], Jr=0.0, g=rb.g),
                  mixer=MixerParams(rb.k_eta, cp.mixer_l, rb.k_m, "x"))
    for variant in ("proposed", "px4_cascade"):            # (proposed diverges there at ~0.96 s)
        c = replace(cp, variant=variant)
        a = reference(eq5, c, steps=1500)
        b = K.simulate(eq5, c, steps=1500)
        assert_same(a.series, b.series)
        assert (a.diverged, a.divergence, a.steps) == (b.diverged, b.divergence, b.steps)


@pytest.mark.parametrize("variant", ["proposed", "pid", *PEER_LAWS])
def test_the_odometry_sensor_kernel_equals_reference(vehicles, variant):
    """plant.sensors at one odometry per plant step: noise, bias random walk and latency per group on the
    odometry's numbers, decoded as the controller decodes them; the kernel draws the sensor's own stream
    (24 normals per measurement); with Dryden wind and a sweep variation (odometry noise off then: the
    sensor replaces it, as on the reference loop)."""
    plant, cp = vehicles["hummingbird"]
    sens = SensorParams(noise=(0.005, 0.002, 0.02, 0.01), bias_walk=(0.002, 0.001, 0.005, 0.002),
                        latency=(0.005, 0.002, 0.0, 0.003), seed=11)
    cp = replace(cp, variant=variant)
    for pl, v in ((replace(plant, sensors=sens), None),
                  (replace(plant, sensors=sens, wind=WINDS["dryden"]), draw_variation(VariationSpec(), 2, 5))):
        a = simulate_variation(pl, cp, v, steps=1500) if v else reference(pl, cp, steps=1500)
        (b,) = K.simulate_many([K.Case(pl, cp, v)], steps=1500, record=True)
        assert K._uncompiled([K.Case(pl, cp, v)]) == []
        assert_same(a.series, b.series)


def test_sensors_at_a_rate_of_their_own_take_the_reference_path_and_say_so(vehicles, monkeypatch, capsys):
    plant, cp = vehicles["hummingbird"]
    monkeypatch.setattr(K, "_TOLD", set())
    slow = replace(plant, sensors=SensorParams(rate=500.0, noise=(0.01, 0.0, 0.0, 0.0), seed=3))
    assert K._uncompiled([K.Case(plant, cp), K.Case(slow, cp)]) == [1]
    assert "plant sensors" in capsys.readouterr().err
    # what `quadsil sim` asks before a run: the vehicle runs compiled, the slow sensor on the reference
    assert K.engine_for(cp, None, plant) == "kernel" and K.engine_for(cp, None, slow) == "python"


def _mixed_batch(vehicles):
    """Runs of both vehicles and the paper's Eq. 5 plant in one batch: the sweep's variations (and none),
    no / constant / Dryden wind with a seed per run, the odometry sensor on some, and the switches a
    group's shared numbers come from (Eq. 42 on a rigid body as torques, initial rotor speeds, off-diagonal
    inertia, a seed beyond what the fast path seeds: that group takes the readable path)."""
    spec = VariationSpec()
    sens = SensorParams(noise=(0.005, 0.002, 0.02, 0.01), bias_walk=(0.002, 0.001, 0.005, 0.002),
                        latency=(0.005, 0.002, 0.0, 0.003), seed=11)
    paper = load("paper")
    bases = {**vehicles, "paper": (plant_from_profile(paper), paper.controller())}
    hb, _ = vehicles["hummingbird"]
    (ix, _, _), (_, iy, _), (_, _, iz) = hb.rigid_body.inertia_kgm2
    special = [
        replace(hb, disturbance=replace(hb.disturbance, scale=0.5, attitude_as_torque=True)),
        replace(hb, initial_rotor_speeds=(500.0, 510.0, 520.0, 530.0)),
        replace(hb, rigid_body=replace(hb.rigid_body, inertia_kgm2=((ix, 2e-4, -1e-4), (2e-4, iy, 3e-4),
                                                                    (-1e-4, 3e-4, iz)), ground=True)),
        replace(hb, wind=replace(WINDS["dryden"], w20=6.0, seed=2**64 + 5)),  # PCG64 takes it, the fast path not
        replace(hb, wind=replace(WINDS["dryden"], w20=7.0, seed=2**40 + 3),    # seeds of two 32-bit words
                sensors=SensorParams(noise=(0.01, 0.0, 0.0, 0.0), seed=2**63 + 9)),
        replace(hb, wind=replace(WINDS["constant"], seed=-1)),                 # a seed nothing reads
    ]
    cases = []
    for name, (plant, cp) in bases.items():
        for i in range(12):
            wind = list(WINDS.values())[i % 3]
            pl = replace(plant, wind=replace(wind, seed=wind.seed + 10 * i))
            if i % 2 and plant.model == "rigid_body":
                pl = replace(pl, sensors=replace(sens, seed=i))
            cases.append(K.Case(pl, cp, draw_variation(spec, 9, i) if i % 4 else None))
    cp = vehicles["hummingbird"][1]
    for j, pl in enumerate(special):
        cases += [K.Case(pl, cp, draw_variation(spec, 5, 3 * j + i)) for i in range(3)]
    return cases


#: _alloc's buffers the kernel fills itself (each block's sines and references): not packed numbers
UNPACKED = ("SIN", "REF")


@pytest.mark.parametrize("compiled_seeding", [True, False])
def test_fast_packing_is_the_readable_packing_byte_for_byte(vehicles, monkeypatch, compiled_seeding):
    """The packing of rigid-body rows without the reference's objects per run (_pack_rigid_rows) makes
    exactly the arrays the readable path makes from them (_pack_rigid of each run's Variation.apply):
    dtype, shape and every byte, on a batch that mixes vehicles, models, winds, sensors and variations,
    the wind's and sensor's streams seeded by the kernel's compiled seeding or by numpy's; and it does
    pack those rows itself (the readable path serves only the group it does not vouch for)."""
    from sim_node.experiments.kernel import packing

    from sim_node.experiments.kernel import engines

    assert K.kernel_available()
    monkeypatch.setattr(packing, "COMPILED_SEEDING", compiled_seeding)
    fills: list[str] = []
    real_fill = engines._fill
    monkeypatch.setattr(engines, "_fill", lambda name: fills.append(name) or real_fill(name))
    cases = _mixed_batch(vehicles)
    readable = K._alloc(cases, 300, False, readable=True)
    calls = []
    real = packing._pack_rigid
    monkeypatch.setattr(packing, "_pack_rigid", lambda *a: calls.append(1) or real(*a))
    fast = K._alloc(cases, 300, False)
    assert len(calls) == 3                       # the group with a seed beyond 2**64 only
    assert ("seed_streams" in fills) == compiled_seeding
    assert set(fast) == set(readable)
    for k in sorted(set(fast) - set(UNPACKED)):
        a, b = fast[k], readable[k]
        assert (a.dtype, a.shape) == (b.dtype, b.shape), k
        assert a.tobytes() == b.tobytes(), (k, np.argwhere(a != b)[:5].tolist())
    rigid = fast["I"][:, K.I_PLANT] == K.PLANT_RIGID
    assert rigid.sum() == 24 + 18 and (fast["I"][:, K.I_WIND] == K.WIND_DRYDEN).sum() > 10
    assert fast["I"][:, K.I_SENS].any() and fast["I"][:, K.I_TORQUE].any()


def test_a_degenerate_inertia_is_refused_as_by_the_reference_without_a_warning(vehicles):
    """A variation whose scaled inertia the rigid body's check refuses (one axis 1e-30 of the others: a
    degenerate matrix) is refused by packing with the reference's own error, both ways of packing, and
    numpy prints no warning on the way (the rows are computed before they are checked)."""
    plant, cp = vehicles["hummingbird"]
    v = Variation(inertia_scale=(1.0, 1.0, 1e-30))
    with pytest.raises(ValueError) as ref:
        v.apply(plant)
    for readable in (False, True):
        cases = [K.Case(replace(plant, wind=WINDS["dryden"]), cp, draw_variation(VariationSpec(), 1, 0)),
                 K.Case(plant, cp, v)]
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(type(ref.value)) as exc:
                K._alloc(cases, 100, False, readable=readable)
        assert str(exc.value) == str(ref.value)


def test_runs_are_grouped_by_their_plant_but_for_the_seeds(vehicles):
    """_alloc's groups (runs packed together) by a key made without building each plant's unseeded copy:
    two plants share a key exactly when their _unseeded copies are equal (a rigid body's wind and sensor
    seeds aside; an Eq. 5 plant's seeds count), equal parts of distinct identity included."""
    from sim_node.experiments.kernel import packing

    hb, _ = vehicles["hummingbird"]
    cf, _ = vehicles["crazyflie"]
    eq5 = plant_from_profile(load("paper"))
    dry = WINDS["dryden"]
    plants = [hb, replace(hb, wind=replace(dry, seed=3)), replace(hb, wind=replace(dry, seed=4)),
              replace(hb, wind=replace(dry, seed=4), sensors=SensorParams(noise=(0.1, 0, 0, 0), seed=9)),
              replace(hb, wind=replace(dry, seed=5), sensors=SensorParams(noise=(0.1, 0, 0, 0), seed=2)),
              replace(hb, wind=replace(dry, w20=9.0, seed=3)), replace(hb, rigid_body=replace(hb.rigid_body)),
              replace(hb, rigid_body=replace(hb.rigid_body, k_m=2e-7)), replace(hb, initial_state=(0.0,) * 12),
              cf, replace(cf, wind=replace(dry, seed=3)), eq5, replace(eq5, wind=replace(dry, seed=3)),
              replace(eq5, wind=replace(dry, seed=4))]
    memo: tuple = ({}, {}, {})
    keys = [packing._group_key(p, memo) for p in plants]
    assert [packing._group_key(p, memo) for p in plants] == keys          # a plant seen before: its key
    for i, a in enumerate(plants):
        for j, b in enumerate(plants):
            assert (keys[i] == keys[j]) == (packing._unseeded(a) == packing._unseeded(b)), (i, j)
    assert len(set(keys)) == 11
