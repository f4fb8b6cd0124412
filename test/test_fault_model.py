"""The fault injector's decisions: seeded, counted, within the requested rates."""

import pytest

from sim_node.rig.faults import FaultInjector, LinkFaults


def test_no_faults_passes_everything_unchanged():
    f = FaultInjector(LinkFaults())
    assert all(f.decide(t * 0.001) == [t * 0.001] for t in range(1000))
    assert f.counts() == {"received": 1000, "dropped": 0, "duplicated": 0, "corrupted": 0}
    assert not any(f.corrupts() for _ in range(1000))


def test_drop_delay_duplicate_rates_and_seed():
    a = FaultInjector(LinkFaults(drop=0.05, delay=0.002, duplicate=0.05), seed=3)
    out = [a.decide(k * 0.001) for k in range(20000)]
    assert 0.04 < a.dropped / 20000 < 0.06
    assert 0.04 < a.duplicated / 19000 < 0.06
    assert all(t == pytest.approx(k * 0.001 + 0.002) for k, ts in enumerate(out) for t in ts)
    b = FaultInjector(LinkFaults(drop=0.05, delay=0.002, duplicate=0.05), seed=3)
    assert [b.decide(k * 0.001) for k in range(20000)] == out


@pytest.mark.parametrize("bad", [dict(drop=1.5), dict(duplicate=-0.1), dict(delay=-1.0)])
def test_invalid_faults_are_rejected(bad):
    with pytest.raises(ValueError):
        LinkFaults(**bad)


def test_corrupt_rate():
    f = FaultInjector(LinkFaults(corrupt=0.05), seed=1)
    hits = sum(f.corrupts() for _ in range(20000))
    assert hits == f.corrupted and 0.04 < hits / 20000 < 0.06
