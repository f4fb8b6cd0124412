"""References: Eq. 41 spiral and the others, analytic derivatives against finite differences."""

import math

import pytest

from quad_rbf_ipid.trajectory import FigureEight, Hover, Spiral, Step, make_reference


def test_spiral_is_eq41():
    s = Spiral()
    for t in (0.0, 0.5, 3.0, 19.9):
        r = s(t)
        a = 1 - math.exp(-0.5 * t)
        assert r[0] == pytest.approx(a * math.sin(t))
        assert r[1] == pytest.approx(a * math.cos(t))
        assert r[2] == pytest.approx(0.1 * t)
        assert r[9] == 1.0


@pytest.mark.parametrize("ref", [Spiral(), FigureEight(climb_rate=0.2), Spiral(radius=2.0, omega=0.5, decay=1.0)])
def test_derivatives_match_finite_differences(ref):
    d = 1e-5
    for t in (0.3, 2.0, 7.5):
        lo, mid, hi = ref(t - d), ref(t), ref(t + d)
        for i in range(3):
            assert mid[3 + i] == pytest.approx((hi[i] - lo[i]) / (2 * d), abs=1e-6)
            assert mid[6 + i] == pytest.approx((hi[3 + i] - lo[3 + i]) / (2 * d), abs=1e-6)


def test_hover_and_step():
    assert Hover((1.0, 2.0, 3.0), 0.5)(4.0)[:3] == (1.0, 2.0, 3.0)
    st = Step(step_time=1.0, step_size=(1.0, 0.0, 0.0, 0.5))
    assert st(0.999)[0] == 0.0 and st(1.0)[0] == 1.0 and st(1.0)[9] == 0.5


def test_make_reference_rejects_unknown():
    with pytest.raises(ValueError, match="spiral"):
        make_reference("loop")
