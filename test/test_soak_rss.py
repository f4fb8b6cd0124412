"""`quadsil soak`'s RSS figures (sim_node/commands/soak.py ``growth``): start and end of a node's RSS
curve, never a sample of a node that was still starting."""

from sim_node.commands.soak import growth

#: a plant's RSS [MiB] sampled each second: importing at 1 s (8.6 MiB, what a busy core showed), stepping
#: from 1.5 s, shut down after 5 s
SHORT = [(1.0, 8.6), (2.0, 60.0), (3.0, 61.0), (4.0, 61.5), (5.0, 62.0)]


def test_a_short_run_starts_its_curve_when_stepping_began():
    g = growth(SHORT, stepping_s=1.5)
    assert (g["start_mib"], g["end_mib"]) == (60.0, 62.0)
    assert abs(g["growth"] - (62.0 / 60.0 - 1.0)) < 1e-12


def test_a_long_run_skips_the_warm_up_after_stepping_began():
    curve = [(float(t), 8.6 if t < 2 else 60.0 + 0.1 * t) for t in range(1, 40)]
    g = growth(curve, skip_s=5.0, tail_s=3.0, stepping_s=2.0)
    assert g["start_mib"] == 60.0 + 0.1 * 7 and g["end_mib"] == 60.0 + 0.1 * 36


def test_without_a_stepping_mark_the_old_window_holds():
    assert growth(SHORT)["start_mib"] == 8.6          # no mark (no progress reports): every sample counts
    assert growth([])["start_mib"] is None
