"""Pure laws: reverse saturation, RBF (Eqs. 11, 12, 27), robust term (Eqs. 18, 19, 28), I-PID/TDE."""

import math

import pytest

from quad_rbf_ipid.laws.ipid import IPID, AccelerationEstimator, IPIDParams
from quad_rbf_ipid.laws.pid import PID, PIDParams
from quad_rbf_ipid.laws.rbf import RBFNetworks, RBFParams
from quad_rbf_ipid.laws.reverse_saturation import reverse_saturation
from quad_rbf_ipid.laws.robust_term import AdaptiveRobustTerms, RobustParams


def one_axis(params_cls, **kw):
    """A part's parameters for a single-axis bank: every per-axis default (4 values) as its first value."""
    from dataclasses import fields

    base = {f.name: f.default[0] for f in fields(params_cls)
            if isinstance(f.default, tuple) and len(f.default) == 4}
    return params_cls(**{**base, **kw})


@pytest.mark.parametrize("v", [0.0, 0.05, -0.05, 0.1, -0.1, 0.0999999])
def test_reverse_saturation_dead_zone(v):
    assert reverse_saturation(v, 0.1) == 0.0


@pytest.mark.parametrize("v", [0.1000001, -0.1000001, 0.5, -3.0, 1e6])
def test_reverse_saturation_identity_outside(v):
    assert reverse_saturation(v, 0.1) == v


def test_rbf_activations_match_eq11_by_hand():
    c = (-1.0, -0.5, 0.0, 0.5, 1.0)
    net = RBFNetworks(one_axis(RBFParams, centers=c, width=15.0, w0=(0.1, 0.01, 0.1, 0.01, 0.1)), n_axes=1)
    e, ed = 0.3, -0.7
    dh = net.step([e], [ed], [0.0])[0]
    for j, cj in enumerate(c):
        by_hand = math.exp(-((e - cj) ** 2 + (ed - cj) ** 2) / (2 * 15.0**2))
        assert net.H[0][j] == pytest.approx(by_hand, rel=1e-15)
    assert dh == pytest.approx(sum(w * hj for w, hj in zip((0.1, 0.01, 0.1, 0.01, 0.1), net.H[0])), rel=1e-15)


def test_rbf_narrow_width_discriminates():
    net = RBFNetworks(one_axis(RBFParams, width=0.25), n_axes=1)
    net.step([1.0], [1.0], [0.0])
    assert net.H[0][4] == pytest.approx(1.0)
    assert net.H[0][0] < 1e-6


def test_rbf_weight_law_eq27():
    w0 = (0.1, 0.01, 0.1, 0.01, 0.1)
    net = RBFNetworks(one_axis(RBFParams, w0=w0, gamma=0.7, sigma=0.2), n_axes=1, h=0.001)
    e, ed, epb = 0.2, 0.1, 0.5 * 0.2 + 28.5 * 0.1
    dh = net.step([e], [ed], [epb])[0]
    H = net.H[0]
    assert dh == pytest.approx(sum(w * a for w, a in zip(w0, H)))        # old weights used
    for j in range(5):
        assert net.W[0][j] == pytest.approx(w0[j] + 0.001 * 0.7 * (epb * H[j] - 0.2 * w0[j]), rel=1e-15)
    net.reset()
    assert net.W[0] == list(w0)


def test_rbf_axes_are_independent():
    net = RBFNetworks(one_axis(RBFParams), n_axes=2)
    net.step([0.1, 0.0], [0.0, 0.0], [1.0, 0.0])
    assert net.W[0] != net.W[1]
    assert net.W[1] == pytest.approx([w - 0.001 * 0.7 * 0.2 * w for w in net.w0])


def test_robust_term_eqs_18_19_28():
    r = AdaptiveRobustTerms(RobustParams(mu1=0.5, mu2=0.2, kappa=0.01, beta=0.001, threshold=0.1, rho0=2.0), n_axes=1)
    e, ed, epb = 0.4, 0.3, 9.0
    ef = r.step([e], [ed], [epb])[0]
    s = 0.5 * e + 0.2 * ed
    assert r.s[0] == pytest.approx(s)
    assert r.eps[0] == pytest.approx(2.0 * s)            # rho before the update
    assert ef == pytest.approx(2.0 * s)                  # 0.52 > N passes the filter
    assert r.rho[0] == pytest.approx(2.0 + 0.001 * 0.01 * (epb * s - 0.001 * 2.0))
    small = AdaptiveRobustTerms(one_axis(RobustParams, rho0=0.1), n_axes=1)
    assert small.step([0.4], [0.3], [0.0])[0] == 0.0     # |eps| = 0.026 < N: filtered out
    assert small.eps[0] != 0.0
    unf = AdaptiveRobustTerms(one_axis(RobustParams, rho0=0.1), filtered=False, n_axes=1)
    assert unf.step([0.4], [0.3], [0.0])[0] == pytest.approx(0.026)


def test_acceleration_estimates():
    a = AccelerationEstimator(1, "velocity_difference", 0.001)
    assert a.step([0.0], [1.0]) == [0.0]                  # k = 0
    assert a.step([0.0], [1.002])[0] == pytest.approx(2.0)
    b = AccelerationEstimator(1, "position_second_difference", 0.001)
    xs = [0.5 * 3.0 * (k * 0.001) ** 2 for k in range(4)]
    out = [b.step([x], [0.0])[0] for x in xs]
    assert out[:2] == [0.0, 0.0]
    assert out[2] == pytest.approx(3.0) and out[3] == pytest.approx(3.0)
    with pytest.raises(ValueError):
        AccelerationEstimator(1, "magic")


def _double_integrator(law_step, M: float, d: float, steps: int, h: float = 0.001):
    """x_dd = u / M + d, regulated to x_r = 1; returns the error history."""
    x, v, errs = 0.0, 0.0, []
    for _ in range(steps):
        u = law_step(1.0 - x, -v, x, v)
        v += h * (u / M + d)
        x += h * v
        errs.append(1.0 - x)
    return errs


def test_tde_cancels_constant_unknown_disturbance():
    """I-PID alone, no model: steady-state error -> 0 under a constant disturbance."""
    M, d = 0.0023, -40.0                   # true inertia and disturbance, unknown to the law
    law = IPID(IPIDParams(kp=8.0, ki=0.002, kd=1.6, m_bar=0.8 * M), n_axes=1)
    acc = AccelerationEstimator(1, "velocity_difference", 0.001)

    def step(e, ed, x, v):
        a = acc.step([x], [v])
        u = law.step([e], [ed], [0.0], a, [0.0])[0]
        law.commit([u])
        return u

    errs = _double_integrator(step, M, d, 15000)
    assert abs(errs[-1]) < 1e-3
    assert max(abs(e) for e in errs[-1000:]) < 1e-3
    # The same loop without TDE memory (a PD on the acceleration) keeps an offset.
    pd = PID(PIDParams(kp=8.0 * 0.8 * M, ki=0.0, kd=1.6 * 0.8 * M), n_axes=1)
    errs_pd = _double_integrator(lambda e, ed, x, v: pd.step([e], [ed])[0], M, d, 15000)
    assert abs(errs_pd[-1]) > 1.0


def test_pid_rectangle_integral_includes_current_sample():
    p = PID(PIDParams(kp=1.0, ki=1.0, kd=0.0), n_axes=1, h=0.5)
    assert p.step([2.0], [0.0])[0] == pytest.approx(2.0 + 1.0)
