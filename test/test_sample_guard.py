"""SampleGuard: one bad stamp is skipped, never latched; only an agreeing run of samples moves the timeline."""

from quad_rbf_ipid.sample_guard import (
    ACCEPT, BACK, DUPLICATE, JUMP, RESYNC_AHEAD, RESYNC_BACK, SampleGuard,
)


def kinds(guard: SampleGuard, ks) -> list[str]:
    return [guard.check(k).kind for k in ks]


def test_next_samples_and_gaps_are_accepted_with_their_spacing():
    g = SampleGuard(max_gap=1000)
    assert g.check(0).kind == ACCEPT
    assert g.check(1).samples == 1
    v = g.check(4)
    assert v.kind == ACCEPT and v.samples == 3            # two samples lost on the way
    assert g.check(4).kind == DUPLICATE and g.last == 4


def test_one_future_stamp_is_skipped_and_the_stream_goes_on():
    g = SampleGuard(max_gap=1000)
    kinds(g, range(0, 100))
    assert g.check(10_100).kind == JUMP                   # 10 s ahead at 1 kHz
    assert kinds(g, range(100, 200)) == [ACCEPT] * 100    # not latched: every later sample accepted
    assert g.jumps == 1 and g.resyncs == 0 and g.last == 199


def test_one_old_stamp_is_skipped_without_reset():
    g = SampleGuard(max_gap=1000)
    kinds(g, range(0, 100))
    assert g.check(3).kind == BACK
    assert g.check(100).kind == ACCEPT and g.backs == 1 and g.resyncs == 0


def test_a_restarted_stream_is_taken_after_confirm_agreeing_samples():
    g = SampleGuard(max_gap=1000, confirm=10)
    kinds(g, range(5000, 5100))
    assert kinds(g, range(0, 9)) == [BACK] * 9
    assert g.check(9).kind == RESYNC_BACK and g.last == 9
    assert g.check(10).kind == ACCEPT


def test_a_long_outage_is_taken_as_resumed_stream():
    g = SampleGuard(max_gap=1000, confirm=10)
    kinds(g, range(0, 100))
    assert kinds(g, range(5000, 5009)) == [JUMP] * 9
    assert g.check(5009).kind == RESYNC_AHEAD


def test_disagreeing_hostile_stamps_never_move_the_timeline():
    g = SampleGuard(max_gap=1000, confirm=10)
    kinds(g, range(0, 100))
    hostile = [10_000 + 10_000 * (i % 2) + i for i in range(200)]     # 10 s / 20 s ahead by turns
    assert set(kinds(g, hostile)) == {JUMP} and g.last == 99
    stuck = [2 ** 40] * 50                                              # one stamp over and over
    assert set(kinds(g, stuck)) == {JUMP} and g.last == 99
    assert g.check(100).kind == ACCEPT
