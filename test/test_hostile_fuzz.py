"""Seeded, time-bounded random fuzzing of bag bytes and parameter values, and the
`quadsil fuzz` table.  A finding is an input whose outcome is not a defined one."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bag_fake_publisher import headless_series, write_series_bag  # noqa: E402

from sim_node.rig import fuzz  # noqa: E402


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    res, h = headless_series(200)
    root = tmp_path_factory.mktemp("fuzzbags")
    out = {}
    for comp in ("none", "zstd"):
        bag = root / f"good_{comp}"
        write_series_bag(bag, res.series, h, compression=comp, chunk_bytes=8 * 1024, run_info={"controller": "pid"})
        out[comp] = bag
    return out


@pytest.mark.slow
@pytest.mark.parametrize("comp", ["none", "zstd"])
def test_random_bag_damage_never_passes_for_data(bags, tmp_path, comp):
    """Random flips / truncations (seeded): the reader returns the original data or raises BagError;
    a repaired bag holds only original messages; no other exception, ever."""
    st = fuzz.fuzz_bag_bytes(bags[comp], tmp_path, n=40, seed=13, budget_s=40.0)
    assert st.tried > 0
    assert not st.findings, st.findings[:5]
    assert st.outcomes.get("read: refused (BagError)", 0) > 0


@pytest.mark.slow
def test_random_parameter_values_are_accepted_in_range_or_rejected_with_a_reason():
    st = fuzz.fuzz_parameters(n=5_000, seed=7, budget_s=20.0)
    assert not st.findings, st.findings[:5]
    assert st.outcomes.get("check_value: accepted, in range", 0) > 0
    assert st.outcomes.get("check_value: rejected with a reason", 0) > 0


@pytest.mark.slow
def test_reader_of_a_truncated_bag_returns_an_exact_prefix(bags, tmp_path):
    """A bag cut anywhere (a killed writer, a full disk): what the reader returns after recovery is
    the original's first messages, bit for bit."""
    import random
    import shutil

    from sim_node.bag.integrity import BagError
    from sim_node.bag.reader import bag_errors, open_reader

    original = fuzz.bag_messages(bags["zstd"])
    rng = random.Random(3)
    size = next(bags["zstd"].glob("*.mcap")).stat().st_size
    for i in range(8):
        bag = tmp_path / f"cut{i}" / "good_zstd"
        shutil.copytree(bags["zstd"], bag)
        f = bag / "good_zstd.mcap"
        f.write_bytes(f.read_bytes()[:rng.randrange(size)])
        (bag / "metadata.yaml").unlink()
        try:
            with bag_errors(bag):
                r = open_reader(bag)            # recovers the killed writer's bag
                r.open()
                got = [(c.topic, int(ts), bytes(raw)) for c, ts, raw in r.messages()]
                r.close()
        except BagError:
            continue                            # cut before any channel: one clear error
        by_topic = {}
        for m in original:
            by_topic.setdefault(m[0], []).append(m)
        for topic in {m[0] for m in got}:
            mine = [m for m in got if m[0] == topic]
            assert mine == by_topic[topic][:len(mine)]


@pytest.mark.cli
def test_quadsil_fuzz_table_without_dds():
    """`quadsil fuzz --no-dds`: every fixed case (profiles, options) has its defined outcome."""
    p = fuzz.quadsil(["fuzz", "--no-dds", "--budget", "2"], timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr[-3000:]
    assert "Traceback" not in p.stdout + p.stderr
    lines = [ln for ln in p.stdout.splitlines() if ln[:4].strip() in {"3", "9", "10"}]
    assert len(lines) >= 20 and all(" yes " in ln for ln in lines), p.stdout
    assert "inputs had their defined outcome" in p.stdout and "did NOT" not in p.stdout
