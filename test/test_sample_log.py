"""The plant's sample log: rows per step in the runner's layout, NaN where a controller signal never came."""

from __future__ import annotations

import math

import numpy as np

from quad_rbf_ipid.messages import REFERENCE_LABELS, internals_labels, split_internals, split_reference
from sim_node.rig.sample_log import SampleLog


def _fill(log: SampleLog, n: int, m: int, skip: set[int]) -> tuple[list, list]:
    rng = np.random.default_rng(3)
    refs, ints = {}, {}
    width = len(internals_labels(m))
    for k in range(n):
        log.add_step(tuple(rng.normal(size=12)), tuple(rng.normal(size=4)), k - 1)
        if k not in skip:
            refs[k] = list(rng.normal(size=len(REFERENCE_LABELS)))
            ints[k] = list(rng.normal(size=width))
            log.add_reference(k, refs[k])
            log.add_internals(k, ints[k], internals_labels(m))
    return refs, ints


def test_rows_come_out_in_the_runner_layout_with_nan_for_missing_steps():
    n, m = 50, 5
    log = SampleLog(n, len(REFERENCE_LABELS))
    refs, ints = _fill(log, n, m, skip={7, 30})
    a = log.arrays(0.001)
    assert a["state"].shape == (n, 12) and a["rotor_speeds"].shape == (n, 4) and a["command_k"][0] == -1
    assert np.allclose(a["t"], np.arange(n) * 0.001)
    assert a["W"].shape == (n, 4, m) and a["eps_f"].shape == (n, 4) and a["x_d_dd"].shape == (n, 4)
    for k in (0, 8, 49):
        assert a["ref"][k].tolist() == split_reference(refs[k])["ref"]
        s = split_internals(ints[k], m)
        assert a["rho"][k].tolist() == s["rho"] and a["W"][k].tolist() == s["W"]
    assert all(math.isnan(x) for x in a["u"][7]) and all(math.isnan(x) for x in a["x_d"][30])
    assert log.missing_internals() == 2


def test_more_steps_than_planned_grow_the_arrays_and_bad_indices_are_ignored():
    log = SampleLog(3, len(REFERENCE_LABELS))
    _fill(log, 10, 2, skip=set())
    log.add_internals(-1, [0.0] * len(internals_labels(2)), internals_labels(2))      # a stamp before step 0: not a row
    log.add_reference(25, [1.0] * len(REFERENCE_LABELS))             # past every logged step: ignored on output
    a = log.arrays(0.001)
    assert a["state"].shape == (10, 12) and a["W"].shape == (10, 4, 2) and a["ref"].shape == (10, 12)
    assert log.missing_internals() == 0


def test_no_controller_signals_means_no_signal_series():
    log = SampleLog(4, len(REFERENCE_LABELS))
    log.add_step((0.0,) * 12, (1.0,) * 4, 0)
    a = log.arrays(0.001)
    assert set(a) == {"t", "state", "rotor_speeds", "command_k"} and log.missing_internals() is None


def test_a_live_law_switch_keeps_both_label_sets():
    """Steps 0-9 labelled by one law (dH, W), 10-19 by another (eso_f): every signal keeps its values
    on its own law's steps and is NaN on the other's; the rig's U never has a gap."""
    log = SampleLog(20, len(REFERENCE_LABELS))
    first = internals_labels(2)
    rig = tuple(first[:16])                                   # U, u_raw, e, e_dot
    other = rig + tuple(f"eso_f_{a}" for a in ("z", "phi", "theta", "psi"))
    for k in range(20):
        log.add_step((0.0,) * 12, (0.0,) * 4, k - 1)
        labels = first if k < 10 else other
        log.add_internals(k, [float(k)] * len(labels), labels)
    a = log.arrays(0.001)
    assert a["u"][:, 0].tolist() == [float(k) for k in range(20)]
    assert np.all(a["dH"][:10] == np.arange(10.0)[:, None]) and np.isnan(a["dH"][10:]).all()
    assert a["W"].shape == (20, 4, 2) and np.isnan(a["W"][10:]).all()
    assert np.isnan(a["eso_f"][:10]).all() and np.all(a["eso_f"][10:] == np.arange(10.0, 20.0)[:, None])
    assert log.missing_internals() == 0
