"""doc/equations.md §15 metric definitions on hand-made series."""

import json

import numpy as np
import pytest

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid.metrics import axis_metrics, compute_metrics, format_comparison, format_table
from sim_node.experiments.runner import read_series, run_profile, write_run

H = 0.001
T = np.arange(5000) * H          # 5 s


def test_rmse_windows_include_t0_and_t3():
    e = np.where(T >= 3.0, 2.0, 1.0)
    m = axis_metrics(T, e)
    assert m["rmse"] == pytest.approx(np.sqrt((3000 * 1 + 2000 * 4) / 5000))
    assert m["rmse_after_3s"] == pytest.approx(2.0)       # t = 3.000 s belongs to the window
    assert m["max_abs_after_3s"] == pytest.approx(2.0)


def test_settling_and_first_reach():
    e = np.full(T.shape, 0.2)
    e[1000:] = 0.01
    e[2500] = -0.06                                   # one excursion
    m = axis_metrics(T, e)
    assert m["first_reach"] == pytest.approx(1.0)
    assert m["settling_time"] == pytest.approx(2.501)  # first sample after the last |e| >= 0.05


def test_settling_edge_cases():
    assert axis_metrics(T, np.full(T.shape, 0.01))["settling_time"] == 0.0
    never = axis_metrics(T, np.full(T.shape, 0.5))
    assert never["settling_time"] is None and never["first_reach"] is None
    last_fails = np.zeros(T.shape)
    last_fails[-1] = 0.05
    assert axis_metrics(T, last_fails)["settling_time"] is None


def test_overshoot_effort_chattering():
    ref = {ax: np.zeros_like(T) for ax in METRIC_AXES}
    ref["psi"] = np.ones_like(T)
    act = {ax: np.zeros_like(T) for ax in METRIC_AXES}
    act["psi"] = np.minimum(T, 1.25)
    u = np.zeros((T.size, 4))
    u[:, 0] = 2.0
    u[3000:, 1] = np.tile([0.0, 1.0], 1000)
    m = compute_metrics(T, act, ref, u, h=H)
    assert m["psi_overshoot_pct"] == pytest.approx(25.0)
    assert m["control_effort"]["U_z"] == pytest.approx(2.0 * 5.0)
    assert m["chattering"]["U_phi"] == pytest.approx(1999 / 2000)   # k = 3000 differs from k = 2999 by 0
    assert m["chattering"]["U_z"] == 0.0
    assert m["steps"] == 5000


def test_negative_overshoot_when_psi_never_reaches():
    ref = {ax: np.zeros_like(T) for ax in METRIC_AXES}
    ref["psi"] = np.ones_like(T)
    act = {ax: np.zeros_like(T) for ax in METRIC_AXES}
    act["psi"] = np.full(T.shape, 0.5)
    assert compute_metrics(T, act, ref)["psi_overshoot_pct"] == pytest.approx(-50.0)


def test_run_folder_has_documented_layout(tmp_path):
    r = run_profile("paper", "proposed", duration=0.5)
    out = write_run(r, tmp_path / "run")
    m = json.loads((out / "metrics.json").read_text())
    assert {"controller", "profile", "duration_s", "steps", "axes", "psi_overshoot_pct", "diverged"} <= set(m)
    assert m["controller"] == "proposed" and m["profile"] == "paper" and m["steps"] == 500
    assert set(m["axes"]) == set(METRIC_AXES)
    assert set(m["axes"]["x"]) >= {"rmse", "rmse_after_3s", "max_abs_after_3s", "settling_time", "first_reach"}
    s = read_series(out)
    assert s["state"].shape == (500, 12) and s["W"].shape == (500, 4, 5) and s["u"].shape == (500, 4)
    assert np.array_equal(s["t"], np.arange(500) * 0.001)
    assert "proposed" in format_table(m)
    assert "ratio" in format_comparison(m, m)
