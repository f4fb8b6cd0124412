"""Bag -> series -> metrics and plots (no DDS): the bag reproduces the run's metrics exactly."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bag_fake_publisher import headless_series, write_series_bag  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STEPS = 3500          # past 3 s, so the "after 3 s" metrics are exercised


def assert_metrics_equal(a: dict, b: dict, keys=("axes", "control_effort", "chattering", "psi_overshoot_pct",
                                                  "steps", "diverged"), rel: float = 1e-9) -> None:
    """Equal metrics; floats within ``rel`` (the headless run's state skips the Odometry round trip,
    which is exact only to ~1e-16, so tracking metrics can differ in the last digit)."""
    def same(x, y, path):
        if isinstance(x, dict):
            assert isinstance(y, dict) and set(x) == set(y), path
            for k in x:
                same(x[k], y[k], f"{path}.{k}")
        elif isinstance(x, float) and isinstance(y, float):
            assert x == pytest.approx(y, rel=rel, abs=1e-12), path
        else:
            assert x == y, (path, x, y)

    for k in keys:
        same(a.get(k), b.get(k), k)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    out = {}
    for ctl in ("proposed", "pid"):
        res, h = headless_series(STEPS, ctl)
        bag = d / ctl / "bag"
        bag.parent.mkdir()
        write_series_bag(bag, res.series, h, profile_path=ROOT / "config" / "paper.yaml",
                         run_info={"controller": ctl, "profile": "paper", "duration_s": STEPS * h})
        out[ctl] = (bag, res)
    return out


def test_series_from_bag_match_the_run(bags):
    from sim_node.bag.reader import read_run

    bag, res = bags["proposed"]
    run = read_run(bag)
    assert run.steps == STEPS and run.h == 0.001 and not run.missing_steps
    for k, v in res.series.items():
        if k == "state":    # through the Odometry conversion (quaternion, body twist)
            np.testing.assert_allclose(run.series[k], v, rtol=0, atol=1e-12)
        else:
            assert np.array_equal(run.series[k], v), k
    assert run.controller == "proposed" and run.profile == "paper"
    assert run.config["profile_yaml"] == (ROOT / "config" / "paper.yaml").read_text()


def test_metrics_from_bag_equal_the_runs(bags):
    from sim_node.bag.reader import read_run

    for ctl, (bag, res) in bags.items():
        m = read_run(bag).metrics()
        assert_metrics_equal(m, res.metrics)
        assert m["controller"] == res.metrics["controller"] and m["profile"] == res.metrics["profile"]
        assert m["duration_s"] == res.metrics["duration_s"]


@pytest.mark.slow
def test_report_one_bag(bags, tmp_path, capsys):
    from sim_node.commands import report as cmd
    from sim_node.bag.report import FIGURES

    bag, res = bags["proposed"]
    out = tmp_path / "rep"
    p = __import__("argparse").ArgumentParser()
    cmd.register(p.add_subparsers())
    args = p.parse_args(["report", str(bag), "--out", str(out)])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert "rmse" in printed and "proposed / paper" in printed
    m = json.loads((out / "metrics.json").read_text())
    assert_metrics_equal(m, json.loads(json.dumps(res.metrics)))
    md = (out / "report.md").read_text()
    for f in FIGURES:
        png = out / f"{f}.png"
        assert png.is_file() and png.stat().st_size > 10_000, f
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({f}.png)" in md


@pytest.mark.slow
def test_report_compares_two_bags(bags, tmp_path):
    from sim_node.bag.report import make_report, tables

    (a, _), (b, rb) = bags["proposed"], bags["pid"]
    rep = make_report([a, b], tmp_path / "cmp", plots=False)
    assert rep.labels == ["proposed", "pid"]
    doc = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert set(doc) == {"proposed", "pid"}
    assert_metrics_equal(doc["pid"], json.loads(json.dumps(rb.metrics)))
    text = tables(rep.metrics)
    assert "rmse: proposed vs pid" in text and "ratio" in text


def test_report_recovers_a_killed_recorders_bag(bags, tmp_path):
    """`quadsil report` on a bag without footer/metadata repairs it first."""
    import shutil

    from sim_node.bag.report import make_report

    bag, res = bags["pid"]
    killed = tmp_path / "bag"
    killed.mkdir()
    data = next(bag.glob("*.mcap")).read_bytes()
    (killed / "bag.mcap").write_bytes(data[: int(len(data) * 0.8)])
    rep = make_report([killed], tmp_path / "rep", plots=False)
    assert 0 < rep.metrics[0]["steps"] < STEPS
    assert (killed / "metadata.yaml").is_file()
    shutil.rmtree(killed)
