"""The shipped viewer layouts: ``config/foxglove_layout.json`` (built here) and ``config/sil.rviz``.

The Foxglove layout is generated, not hand-edited, because its plots address
the controller's labelled vectors by index (``/controller/internals.position[i]``,
Foxglove message-path syntax): :func:`foxglove_layout` takes the indices from
:func:`quad_rbf_ipid.messages.internals_labels`, so a change of the labels
shows up as a difference to the shipped file (a test compares them).

    python -m sim_node.bag.layouts [--centers 5] [--out config/foxglove_layout.json]

Panels: a 3D view in ``odom`` (reference path, travelled path, vehicle markers,
odometry), then tabs: ``tracking`` (x, y, z, psi against their reference), one
tab per control axis (z, phi, theta, psi) with plots of e, U, dH, eps_f, rho and
the RBF weights W, and ``parameters`` (Foxglove's Parameters panel for a live
connection; the recorded ``/quadsil/parameters`` snapshot for a bag).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from quad_rbf_ipid.messages import CONTROL_AXES, REFERENCE_LABELS, internals_labels

#: Topics (absolute names, as in a bag of ``quadsil run``) the layouts show.
ODOM, INTERNALS, REFERENCE = "/odom", "/controller/internals", "/controller/reference"
MARKERS, TRAIL, REFERENCE_PATH, PARAMETERS = ("/vehicle/markers", "/vehicle/path", "/controller/reference_path",
                                              "/quadsil/parameters")
#: Per-axis signal groups plotted, with their plot titles (labels: ``{group}_{axis}``, W: ``W_{axis}_{j}``).
AXIS_SIGNALS: tuple[tuple[str, str], ...] = (
    ("e", "tracking error e"), ("U", "control input U"), ("dH", "RBF estimate dH"),
    ("eps_f", "filtered residual eps_f"), ("rho", "robust gain rho"), ("W", "RBF weights W"),
)
_COLOURS = ("#4e98e2", "#f5774d", "#61cbff", "#b5d05b", "#ea5bb3", "#f7df71")


def _series(topic: str, labels: Sequence[str], label: str, idx_label: str | None = None) -> dict[str, Any]:
    i = list(labels).index(idx_label or label)
    return {"value": f"{topic}.position[{i}]", "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    for p, c in zip(paths, _COLOURS * 4):
        p.setdefault("color", c)
    return {"foxglovePanelTitle": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True,
            "showLegend": True, "legendDisplay": "floating", "showPlotValuesInLegend": False, "isSynced": True,
            "xAxisVal": "timestamp", "sidebarDimension": 240}


def _split(ids: Sequence[Any], direction: str) -> Any:
    """A balanced mosaic of panel ids (or sub-layouts) along ``direction`` (row | column)."""
    if len(ids) == 1:
        return ids[0]
    mid = (len(ids) + 1) // 2
    return {"first": _split(ids[:mid], direction), "second": _split(ids[mid:], direction),
            "direction": direction, "splitPercentage": 100.0 * mid / len(ids)}


def foxglove_layout(n_centers: int = 5) -> dict[str, Any]:
    """The Foxglove layout (importable with Layouts -> Import from file) for a controller with
    ``n_centers`` RBF centres (the ``rbf.centers`` length; 5 in the shipped profiles)."""
    if n_centers < 1:
        raise ValueError(f"n_centers: expected >= 1, got {n_centers!r}")
    labels = internals_labels(n_centers)
    config: dict[str, Any] = {}
    config["3D!sil"] = {
        "foxglovePanelTitle": "vehicle (odom)",
        "cameraState": {"perspective": True, "distance": 6.0, "phi": 55.0, "thetaOffset": 45.0,
                        "targetOffset": [0.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 1000.0},
        "followMode": "follow-none", "followTf": "odom",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.3}},
        "transforms": {},
        "topics": {
            REFERENCE_PATH: {"visible": True, "lineWidth": 0.02, "gradient": ["#19ff00ff", "#19ff00ff"]},
            TRAIL: {"visible": True, "lineWidth": 0.02, "gradient": ["#ffa500ff", "#ffa500ff"]},
            MARKERS: {"visible": True},
            ODOM: {"visible": True, "type": "axis", "axisScale": 0.25},
        },
        "layers": {"grid": {"visible": True, "label": "Grid", "instanceId": "grid", "layerId": "foxglove.Grid",
                            "frameId": "odom", "size": 10, "divisions": 20, "lineWidth": 1, "color": "#248eff",
                            "position": [0, 0, 0], "rotation": [0, 0, 0]}},
    }
    tabs = []
    # tracking: position and yaw against the reference
    ids = []
    for ax, (st, ref) in {"x": (0, "x_r"), "y": (1, "y_r"), "z": (2, "z_r")}.items():
        pid = f"Plot!track_{ax}"
        config[pid] = _plot(f"{ax} and {ref} [m]", [
            {"value": f"{ODOM}.pose.pose.position.{ax}", "enabled": True, "timestampMethod": "receiveTime",
             "label": ax},
            _series(REFERENCE, REFERENCE_LABELS, ref)])
        ids.append(pid)
    config["Plot!track_psi"] = _plot("psi_r, psi_d [rad]", [_series(REFERENCE, REFERENCE_LABELS, "psi_r"),
                                                            _series(REFERENCE, REFERENCE_LABELS, "psi_d")])
    ids.append("Plot!track_psi")
    tabs.append({"title": "tracking", "layout": _split([_split(ids[:2], "row"), _split(ids[2:], "row")], "column")})
    for ax in CONTROL_AXES:
        ids = []
        for group, title in AXIS_SIGNALS:
            pid = f"Plot!{group}_{ax}"
            if group == "W":
                paths = [_series(INTERNALS, labels, f"W_{ax}_{j}") for j in range(n_centers)]
            else:
                paths = [_series(INTERNALS, labels, f"{group}_{ax}")]
            config[pid] = _plot(f"{title} ({ax})", paths)
            ids.append(pid)
        rows = [_split(ids[i:i + 2], "row") for i in range(0, len(ids), 2)]
        tabs.append({"title": ax, "layout": _split(rows, "column")})
    config["Parameters!live"] = {"foxglovePanelTitle": "parameters (live connection)"}
    config["RawMessages!params"] = {"foxglovePanelTitle": "parameters (recorded snapshot)",
                                    "topicPath": f"{PARAMETERS}.data", "diffEnabled": False,
                                    "diffMethod": "custom", "diffTopicPath": "", "showFullMessageForDiff": False}
    tabs.append({"title": "parameters", "layout": _split(["Parameters!live", "RawMessages!params"], "row")})
    config["Tab!signals"] = {"activeTabIdx": 0, "tabs": tabs}
    return {
        "configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1.0},
        "layout": {"first": "3D!sil", "second": "Tab!signals", "direction": "row", "splitPercentage": 45.0},
    }


def layout_topics(layout: dict[str, Any]) -> set[str]:
    """Every topic a Foxglove layout names (3D topics, plot paths, raw-message paths)."""
    out: set[str] = set()
    for cfg in layout["configById"].values():
        out |= set(cfg.get("topics", {}))
        for p in cfg.get("paths", []):
            out.add(p["value"].split(".", 1)[0])
        if "topicPath" in cfg:
            out.add(cfg["topicPath"].split(".", 1)[0])
    return out


def render(layout: dict[str, Any]) -> str:
    """The layout as the shipped file's text."""
    return json.dumps(layout, indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_node.bag.layouts", description=__doc__.split("\n\n")[0])
    ap.add_argument("--centers", type=int, default=5, help="RBF centres of the controller (default 5)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "config" / "foxglove_layout.json"))
    args = ap.parse_args(argv)
    try:
        text = render(foxglove_layout(args.centers))
    except ValueError as exc:
        print(f"layouts: {exc}", file=sys.stderr)
        return 2
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
