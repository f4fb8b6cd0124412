"""Read a SIL bag back: runner-layout series and the run's configuration (rosbags AnyReader).

:func:`read_run` returns a :class:`BagRun` whose ``series`` has exactly the
layout of :func:`sim_node.experiments.runner.simulate` (``t`` N, ``state`` N×12, ``ref``
N×12, ``x_d``/``x_d_dot``/``x_d_dd`` N×4, ``e``, ``e_dot``, ``u``, ``u_raw``,
``rotor_speeds``, ``dH``, ``eps``, ``eps_f``, ``rho`` N×4, ``W`` N×4×M), so
:func:`sim_node.experiments.runner.metrics_from_series` gives the live run's metrics:

* sample k is a step present on ``odom``, ``controller/reference`` and
  ``controller/internals`` with the same stamp (t_k = k h); ``rotor_speeds`` of
  that stamp fills ``rotor_speeds`` (NaN where missing);
* ``t`` = k h with k = stamp / h (h from the plant's ``step_size`` parameter, the
  profile, or the stamps), i.e. bit-identical to the runner's ``arange(N) * h``;
* ``state`` from Odometry with the contract's conversion
  (:mod:`quad_rbf_ipid.messages`), the references and internals from the
  labelled JointStates by label (order-independent).

:func:`run_config` recovers the configuration: the profile YAML, the full
parameter sets read at start, and every parameter change (``/parameter_events``)
with its time; :func:`parameters_at` applies them up to a time.
"""

from __future__ import annotations

import contextlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from quad_rbf_ipid import CONTROL_AXES
from quad_rbf_ipid import messages as _msgs
from quad_rbf_ipid.messages import decode_stamp, odom_fields_to_state, state_to_odom_fields
from sim_node.bag import (CD_LOST, CD_PARAMETERS, CD_PROFILE_PATH, CD_PROFILE_YAML, CD_RECOVERED, CD_RUN_INFO,
                          PARAMETERS_TOPIC, PROFILE_TOPIC, RUN_INFO_TOPIC)
from sim_node.bag.integrity import BagError
from sim_node.experiments.series import STATE_WIDTH

REF_LABELS = _msgs.REFERENCE_LABELS[0:12]
XD_LABELS = _msgs.REFERENCE_LABELS[12:16]
XD_DOT_LABELS = _msgs.REFERENCE_LABELS[16:20]
XD_DD_LABELS = _msgs.REFERENCE_LABELS[20:24]
U_LABELS = _msgs.internals_labels(0)[0:4]
INTERNAL_GROUPS = _msgs.INTERNAL_GROUPS[1:]          # u is U_LABELS


def topic_suffix(topic: str, suffix: str) -> bool:
    """``/ns/controller/internals`` matches ``controller/internals``."""
    return topic == "/" + suffix or topic.endswith("/" + suffix)


# --------------------------------------------------------------------------- odom -> state
def state_as_received(state) -> np.ndarray:
    """States (N×12) as the controller decodes them from ``odom``: through the Odometry round trip
    (quaternion, body twist) with the yaw unwrapped against the previous sample.

    The bag holds the Odometry, not the plant's float state, so metrics from a bag equal
    metrics computed from ``state_as_received(plant_log["state"])`` bit for bit, and the
    plant's own state to ~1e-16 per entry.
    """
    out, psi = [], None
    for row in np.asarray(state, dtype=float):
        f = state_to_odom_fields(tuple(float(x) for x in row))
        st = odom_fields_to_state(f.position, f.orientation, f.linear, f.angular, psi)
        psi = st[5]
        out.append(st)
    return np.asarray(out, dtype=float).reshape(-1, 12)


#: the plant's log line when it stops a diverged run (sim_node.rig.plant_node._publish_sample)
_DIVERGED_RE = re.compile(r"diverged at t = ([-+0-9.eE]+) s \(k = (\d+)\): (.*); stopping")


# --------------------------------------------------------------------------- bag access
@contextlib.contextmanager
def bag_errors(bag: str | Path):
    """Any failure while reading ``bag`` becomes one :class:`BagError` line (never a traceback):
    whatever rosbags, zstd or a CDR decoder raise on bytes that are not what they claim to be."""
    try:
        yield
    except BagError:
        raise
    except (MemoryError, RecursionError, Exception) as exc:  # noqa: BLE001 - the reading boundary
        text = " ".join(str(exc).split())[:160]
        raise BagError(f"{bag}: cannot read the bag ({type(exc).__name__}: {text})") from None


def open_reader(bag: str | Path, *, recover: bool = True):
    """An opened-able AnyReader for ``bag``: a killed recorder's bag is recovered first (if
    ``recover``); a damaged one (checksums, metadata.yaml) raises BagDamaged; either way the bag's
    checksums are verified before anything is read."""
    from rosbags.highlevel import AnyReader

    from sim_node.bag.recover import damage, ensure_readable, needs_recovery

    bag = Path(bag)
    if recover:
        ensure_readable(bag)
    else:
        why = needs_recovery(bag) or damage(bag)
        if why is not None:
            from sim_node.bag.integrity import BagDamaged

            raise BagDamaged(f"{bag}: {why}; `quadsil bag-recover {bag}` keeps the intact part")
    return AnyReader([bag])


def bag_custom_data(bag: str | Path) -> dict[str, str]:
    """metadata.yaml's custom_data ({} if there is none; BagError if metadata.yaml is unusable)."""
    import yaml

    from sim_node.bag.integrity import metadata_damage

    p = Path(bag) / "metadata.yaml"
    if not p.is_file():
        return {}
    bad = metadata_damage(bag)
    if bad is not None:
        raise BagError(f"{bag}: {bad}")
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    info = (yaml.load(p.read_text(), Loader=loader) or {}).get("rosbag2_bagfile_information", {})
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


def recovered_note(bag: str | Path) -> str | None:
    """What ``bag-recover`` did to ``bag`` (from custom_data), as one sentence; None if it is original."""
    raw = bag_custom_data(bag).get(CD_RECOVERED)
    if not raw:
        return None
    try:
        d = json.loads(raw)
    except ValueError:
        return "recovered by bag-recover"
    parts = []
    dam = d.get("damaged_chunks") or []
    if not dam and d.get("stop_reason") == "footer":
        return None                      # complete file, only metadata/indexes rebuilt: nothing lost
    if dam:
        spans = ", ".join(f"{c['t0_ns'] / 1e9:.3f}-{c['t1_ns'] / 1e9:.3f} s" for c in dam[:5])
        parts.append(f"{len(dam)} damaged chunk(s) dropped ({spans}{' ...' if len(dam) > 5 else ''})")
    if d.get("kept_bytes") is not None and d.get("file_bytes") and d.get("stop_reason") != "footer":
        parts.append(f"cut at byte {d['kept_bytes']} of {d['file_bytes']} ({d.get('stop_reason')})")
    return "recovered by bag-recover" + (": " + "; ".join(parts) if parts else " (metadata rebuilt)")


def lost_messages(bag: str | Path) -> dict[str, int]:
    """Topic -> messages the recorder never got, as it counted them (custom_data); {} when none were lost."""
    raw = bag_custom_data(bag).get(CD_LOST)
    if not raw:
        return {}
    try:
        return {str(k): int(v) for k, v in json.loads(raw).items()}
    except (ValueError, AttributeError, TypeError):
        return {}


@dataclass
class BagRun:
    """A run read back from a bag."""

    bag: Path
    series: dict[str, np.ndarray]
    h: float
    config: dict[str, Any]
    counts: dict[str, int]
    missing_steps: list[int] = field(default_factory=list)
    recovered: str | None = None        # what bag-recover did to this bag (None: original)
    lost: dict[str, int] = field(default_factory=dict)   # topic -> messages the recorder never got
    diverged: bool = False
    divergence: str | None = None
    controller: str = ""
    profile: str = ""
    duration_s: float | None = None

    @property
    def steps(self) -> int:
        return int(self.series["t"].shape[0])

    @property
    def partial(self) -> str | None:
        """Why the metrics cover less than the run (a repaired bag, messages the recorder lost, steps
        missing), one sentence; None for a complete bag."""
        parts = [self.recovered] if self.recovered else []
        if self.lost:
            parts.append(f"the recorder lost {sum(self.lost.values())} messages ("
                         + ", ".join(f"{k} {v}" for k, v in self.lost.items()) + ")")
        if self.missing_steps:
            parts.append(f"{len(self.missing_steps)} steps missing")
        return "; ".join(parts) + "; metrics cover the recorded part only" if parts else None

    def metrics(self) -> dict[str, Any]:
        """doc/equations.md §15 metrics, computed exactly like the live run
        (:func:`sim_node.experiments.runner.metrics_from_series`)."""
        from sim_node.experiments.runner import metrics_from_series

        return metrics_from_series(
            self.series, h=self.h, controller=self.controller, profile=self.profile,
            duration_s=self.duration_s if self.duration_s is not None else self.steps * self.h,
            diverged=self.diverged, divergence=self.divergence)


def _param_value(v) -> Any:
    """rcl_interfaces/ParameterValue (rosbags object) -> Python."""
    t = int(v.type)
    if t == 1:
        return bool(v.bool_value)
    if t == 2:
        return int(v.integer_value)
    if t == 3:
        return float(v.double_value)
    if t == 4:
        return str(v.string_value)
    if t == 5:
        return [int(x) for x in v.byte_array_value]
    if t == 6:
        return [bool(x) for x in v.bool_array_value]
    if t == 7:
        return [int(x) for x in v.integer_array_value]
    if t == 8:
        return [float(x) for x in v.double_array_value]
    if t == 9:
        return [str(x) for x in v.string_array_value]
    return None


def run_config(bag: str | Path, *, reader=None) -> dict[str, Any]:
    """Profile text, parameter sets at start and every parameter change, from the bag alone.

    ``{"profile_yaml", "profile_path", "run_info", "parameters": {node: {name: value}},
    "parameters_stamp_ns": {node: ns}, "changes": [{"t", "stamp_ns", "node", "name",
    "value", "kind"}]}`` (``kind``: new | changed | deleted).
    """
    bag = Path(bag)
    with bag_errors(bag):
        return _run_config(bag, reader)


def _run_config(bag: Path, reader) -> dict[str, Any]:
    cd = bag_custom_data(bag)
    out: dict[str, Any] = {"profile_yaml": cd.get(CD_PROFILE_YAML), "profile_path": cd.get(CD_PROFILE_PATH),
                           "run_info": json.loads(cd[CD_RUN_INFO]) if cd.get(CD_RUN_INFO) else {},
                           "parameters": json.loads(cd[CD_PARAMETERS]) if cd.get(CD_PARAMETERS) else {},
                           "parameters_stamp_ns": {}, "changes": []}
    own = reader is None
    r = open_reader(bag) if own else reader
    if own:
        r.open()
    try:
        conns = [c for c in r.connections if c.topic in (PROFILE_TOPIC, PARAMETERS_TOPIC, RUN_INFO_TOPIC)
                 or c.topic == "/parameter_events"]
        for c, ts, raw in (r.messages(connections=conns) if conns else ()):   # ([] would mean: all)
            msg = r.deserialize(raw, c.msgtype)
            if c.topic == PROFILE_TOPIC:
                out["profile_yaml"] = out["profile_yaml"] or msg.data
            elif c.topic == RUN_INFO_TOPIC:
                if not out["run_info"]:
                    out["run_info"] = json.loads(msg.data)
            elif c.topic == PARAMETERS_TOPIC:
                d = json.loads(msg.data)
                out["parameters"][d["node"]] = d["parameters"]
                out["parameters_stamp_ns"][d["node"]] = ts
            else:
                for kind, plist in (("new", msg.new_parameters), ("changed", msg.changed_parameters),
                                    ("deleted", msg.deleted_parameters)):
                    for p in plist:
                        out["changes"].append({"t": ts / 1e9, "stamp_ns": int(ts), "node": msg.node,
                                               "name": p.name, "kind": kind,
                                               "value": None if kind == "deleted" else _param_value(p.value)})
    finally:
        if own:
            r.close()
    return out


def parameters_at(config: Mapping[str, Any], node: str, t: float | None = None) -> dict[str, Any]:
    """Parameters of ``node`` at sim time ``t`` (default: the end): start set + changes after it up to t."""
    params = dict(config["parameters"].get(node, {}))
    t0 = config.get("parameters_stamp_ns", {}).get(node)
    for ch in config["changes"]:
        if ch["node"] != node or (t is not None and ch["t"] > t):
            continue
        if t0 is not None and ch["stamp_ns"] < t0 and ch["name"] in params:
            continue          # older than the snapshot, which already holds it
        if ch["kind"] == "deleted":
            params.pop(ch["name"], None)
        else:
            params[ch["name"]] = ch["value"]
    return params


def _find_node(params: Mapping[str, Any], name: str) -> str | None:
    return next((k for k in params if k == "/" + name or k.endswith("/" + name)), None)


# --------------------------------------------------------------------------- series
# Fast CDR access (little-endian XCDR1, as Fast DDS writes it).  Every message is
# checked against the layout of the topic's first message, which is verified
# against a full rosbags deserialization; anything else falls back to it.
def _align(off: int, a: int) -> int:
    return 4 + ((off - 4 + a - 1) // a) * a


def _skip_string(raw, off: int) -> int:
    off = _align(off, 4)
    (n,) = np.frombuffer(raw, "<u4", 1, off)
    return off + 4 + int(n)


def _jointstate_layout(raw) -> tuple[int, int, int, int]:
    """(prefix end, position count, position offset, end of position) of a JointState CDR."""
    off = _skip_string(raw, 12)                       # header.stamp, header.frame_id
    off = _align(off, 4)
    (n_names,) = np.frombuffer(raw, "<u4", 1, off)
    off += 4
    for _ in range(int(n_names)):
        off = _skip_string(raw, off)
    off = _align(off, 4)
    prefix_end = off
    (n_pos,) = np.frombuffer(raw, "<u4", 1, off)
    off = _align(off + 4, 8) if n_pos else off + 4
    return prefix_end, int(n_pos), off, off + 8 * int(n_pos)


def _jointstate_velocity(raw, pos_end: int) -> np.ndarray:
    off = _align(pos_end, 4)
    (n,) = np.frombuffer(raw, "<u4", 1, off)
    off = _align(off + 4, 8) if n else off + 4
    return np.frombuffer(raw, "<f8", int(n), off).astype(float)


class _JointStates:
    """stamp -> position (or velocity) array of a JointState topic, and its labels.

    The first message per stamp is kept: on ``rotor_speeds`` that is the law's answer to the sample;
    a later one with the same stamp is a re-answer (a repeated sample, the realtime watchdog's safe
    output), not what the law computed.  The labels may change during a run (a live switch to
    another law puts other signals on ``controller/internals``): ``labels`` is then the union in
    order of first appearance, and :meth:`matrix` places each message's values under its own labels
    (NaN where a message had no such label)."""

    def __init__(self, r, field_name: str = "position") -> None:
        self.r, self.field = r, field_name
        self.labels: list[str] | None = None
        self.out: dict[int, np.ndarray] = {}
        #: binary layouts seen (layout, the bytes before the values, labels): the fast path
        self.layouts: list[tuple[tuple[int, int, int, int], bytes, tuple[str, ...]]] = []
        #: stamps whose message had other labels than the first message: stamp -> those labels
        self.other_labels: dict[int, tuple[str, ...]] = {}
        self._first: tuple[str, ...] = ()
        self._known: set[tuple[str, ...]] = set()

    def matrix(self, stamps: Sequence[int]) -> np.ndarray:
        """Rows for ``stamps`` under :attr:`labels` (the union, NaN where a row's message lacked a label)."""
        n = len(stamps)
        if not self.other_labels:
            return np.asarray([self.out[s] for s in stamps], dtype=float).reshape(n, -1)
        col = {lab: i for i, lab in enumerate(self.labels or [])}
        M = np.full((n, len(col)), np.nan)
        for i, s in enumerate(stamps):
            labs = self.other_labels.get(s)
            if labs is None:                   # the first message's labels: the union's first columns
                M[i, :len(self._first)] = self.out[s]
            else:
                M[i, [col[lab] for lab in labs]] = self.out[s]
        return M

    def feed(self, c, raw) -> None:
        if raw[1] == 1:                        # little-endian CDR: try the layouts seen so far (one per label set)
            for lay, prefix, names in self.layouts:
                if raw[12:lay[0]] == prefix:
                    ns = decode_stamp(raw)
                    if ns not in self.out:
                        self._keep(ns, names, np.frombuffer(raw, "<f8", lay[1], lay[2]).astype(float)
                                   if self.field == "position" else _jointstate_velocity(raw, lay[3]))
                    return
        m = self.r.deserialize(raw, c.msgtype)
        names = tuple(m.name)
        st = m.header.stamp
        ns = st.sec * 1_000_000_000 + st.nanosec
        vals = np.asarray(getattr(m, self.field), dtype=float)
        if ns in self.out:
            return
        if self.labels is not None and names != self._first and len(names) != len(vals):
            return                             # a malformed message: no labels for its values
        self._keep(ns, names, vals)
        if raw[1] == 1 and len(self.layouts) < 8:
            try:
                lay = _jointstate_layout(raw)
                fast = (np.frombuffer(raw, "<f8", lay[1], lay[2]) if self.field == "position"
                        else _jointstate_velocity(raw, lay[3]))
            except (ValueError, IndexError):
                return
            if fast.shape == vals.shape and np.array_equal(fast, vals, equal_nan=True):
                self.layouts.append((lay, raw[12:lay[0]], names))

    def _keep(self, ns: int, names: tuple[str, ...], vals: np.ndarray) -> None:
        if self.labels is None:
            self.labels, self._first = list(names), names
        elif names != self._first:             # another law's signals (a live switch)
            self.other_labels[ns] = names
            if names not in self._known:
                self._known.add(names)
                self.labels = list(_msgs.union_labels([self.labels, names]))
        self.out[ns] = vals


def _odom_layout(raw) -> tuple[int, int]:
    """(prefix end, offset of the 85 doubles: pose 7, pose covariance 36, twist 6, twist covariance 36)."""
    off = _skip_string(raw, 12)                       # header.frame_id
    off = _skip_string(raw, off)                      # child_frame_id
    return off, _align(off, 8)


class _Odometry:
    """stamp -> state12 of an Odometry topic (the contract's conversion)."""

    def __init__(self, r, conv) -> None:
        self.r, self.conv = r, conv
        self.out: dict[int, tuple[float, ...]] = {}
        self.prefix: bytes | None = None
        self.layout: tuple[int, int] | None = None
        self.psi: float | None = None          # previous yaw, for unwrapping (messages arrive in order)

    def feed(self, c, raw) -> None:
        lay = self.layout
        if lay is not None and raw[1] == 1 and raw[12:lay[0]] == self.prefix:
            d = np.frombuffer(raw, "<f8", 49, lay[1]).tolist()
            s = self.conv((d[0], d[1], d[2]), (d[3], d[4], d[5], d[6]), (d[43], d[44], d[45]),
                          (d[46], d[47], d[48]), self.psi)
            self.psi = s[5]
            self.out[decode_stamp(raw)] = tuple(s)
            return
        m = self.r.deserialize(raw, c.msgtype)
        st = m.header.stamp
        pp, oo = m.pose.pose.position, m.pose.pose.orientation
        tl, ta = m.twist.twist.linear, m.twist.twist.angular
        fields = ((pp.x, pp.y, pp.z), (oo.x, oo.y, oo.z, oo.w), (tl.x, tl.y, tl.z), (ta.x, ta.y, ta.z))
        s = self.conv(*fields, self.psi)
        self.psi = s[5]
        self.out[st.sec * 1_000_000_000 + st.nanosec] = tuple(s)
        if self.prefix is None and raw[1] == 1:
            try:
                lay = _odom_layout(raw)
                d = np.frombuffer(raw, "<f8", 49, lay[1]).tolist()
            except (ValueError, IndexError):
                return
            if ((d[0], d[1], d[2]), (d[3], d[4], d[5], d[6]), (d[43], d[44], d[45]), (d[46], d[47], d[48])) == fields:
                self.layout, self.prefix = lay, raw[12:lay[0]]


def read_run(bag: str | Path, *, recover: bool = True) -> BagRun:
    """Series (runner layout), configuration and counts of a recorded run.

    Raises :class:`BagError` (one line) for a bag that is damaged or cannot be read; a bag that
    ``bag-recover`` repaired reads as what it kept, with ``BagRun.recovered`` saying so."""
    bag = Path(bag)
    with bag_errors(bag):
        run = _read_run(bag, recover)
        run.recovered = recovered_note(bag)
        run.lost = lost_messages(bag)
        return run


def _read_run(bag: Path, recover: bool) -> BagRun:
    r = open_reader(bag, recover=recover)
    r.open()
    try:
        counts = {c.topic: c.msgcount for c in r.connections}
        config = run_config(bag, reader=r)

        def conn_for(suffix: str):
            cs = [c for c in r.connections if topic_suffix(c.topic, suffix)]
            return cs[0] if cs else None

        c_odom, c_ref = conn_for("odom"), conn_for("controller/reference")
        c_int, c_rot = conn_for("controller/internals"), conn_for("rotor_speeds")
        if c_odom is None:
            raise ValueError(f"{bag}: no odom topic")
        handlers = {c_odom.id: _Odometry(r, odom_fields_to_state)}
        h_ref, h_int, h_rot = _JointStates(r), _JointStates(r), _JointStates(r, "velocity")
        for c, hd in ((c_ref, h_ref), (c_int, h_int), (c_rot, h_rot)):
            if c is not None:
                handlers[c.id] = hd
        conns = [c for c in r.connections if c.id in handlers]
        for c, _ts, raw in r.messages(connections=conns):         # one pass over the chunks
            handlers[c.id].feed(c, raw)
        plant_divergence = None                # (k, reason) from the plant's /rosout line
        logs = [c for c in r.connections if c.topic == "/rosout"]
        for c, _ts, raw in (r.messages(connections=logs) if logs else ()):   # ([] would mean: all)
            m = r.deserialize(raw, c.msgtype)
            hit = _DIVERGED_RE.search(m.msg) if "diverged" in m.msg else None
            if hit and (m.name == "plant" or m.name.endswith(".plant")):
                plant_divergence = (int(hit.group(2)), hit.group(3))
        states = handlers[c_odom.id].out
        ref_labels, refs = h_ref.labels, h_ref.out
        int_labels, ints = h_int.labels, h_int.out
        rot = h_rot.out
    finally:
        r.close()

    h = _step_size(config, sorted(states))
    if not (isinstance(h, float) and 1e-6 <= h <= 1.0):
        raise BagError(f"{bag}: step size {h!r} s from the bag is not plausible (expected 1e-6..1 s)")
    h_ns = int(round(h * 1e9))
    stamps = sorted(set(states) & set(refs) & set(ints)) if (refs and ints) else sorted(states)
    ks = [s // h_ns if s % h_ns == 0 else int(round(s / h_ns)) for s in stamps]
    missing = sorted(set(range(ks[-1] + 1)) - set(ks)) if ks else []
    n = len(stamps)
    series: dict[str, np.ndarray] = {"t": np.asarray(ks, dtype=float) * h if missing else np.arange(n, dtype=float) * h}
    series["state"] = np.asarray([states[s] for s in stamps], dtype=float).reshape(n, STATE_WIDTH)
    if refs and ints:
        ri = {k: i for i, k in enumerate(ref_labels or [])}
        ii = {k: i for i, k in enumerate(int_labels or [])}
        R = h_ref.matrix(stamps)
        I = h_int.matrix(stamps)

        def cols(M, index, labels):
            if all(x in index for x in labels):
                return M[:, [index[x] for x in labels]]
            return np.full((n, len(labels)), np.nan)

        series["ref"] = cols(R, ri, REF_LABELS)
        series["x_d"] = cols(R, ri, XD_LABELS)
        series["x_d_dot"] = cols(R, ri, XD_DOT_LABELS)
        series["x_d_dd"] = cols(R, ri, XD_DD_LABELS)
        series["u"] = cols(I, ii, U_LABELS)
        for g in INTERNAL_GROUPS:
            series[g] = cols(I, ii, tuple(f"{g}_{a}" for a in CONTROL_AXES))
        m_rbf = 0
        while f"W_{CONTROL_AXES[0]}_{m_rbf}" in ii:
            m_rbf += 1
        series["W"] = np.stack([cols(I, ii, tuple(f"W_{a}_{j}" for j in range(m_rbf))) for a in CONTROL_AXES],
                               axis=1) if m_rbf else np.zeros((n, 4, 0))
        # any other law's declared signals (quad_rbf_ipid.laws.interface.Signal), by their labels
        for k, v in _msgs.split_labelled(list(int_labels or []), I).items():
            series.setdefault(k, v)
    series["rotor_speeds"] = np.asarray([rot.get(s, np.full(4, np.nan)) for s in stamps], dtype=float).reshape(n, 4)

    from sim_node.experiments.runner import divergence_reason

    diverged, why = False, None
    for i in range(n):
        reason = divergence_reason(tuple(series["state"][i]))
        if reason is not None:
            diverged, why = True, f"{reason} at t = {series['t'][i]:.3f} s"
            series = {k: v[:i] for k, v in series.items()}
            break
    if not diverged and plant_divergence is not None:
        k, reason = plant_divergence
        diverged, why = True, f"{reason} at t = {k * h:.3f} s"
    info = config.get("run_info") or {}
    cnode = _find_node(config["parameters"], "controller")
    pnode = _find_node(config["parameters"], "plant")
    controller = info.get("controller") or (config["parameters"][cnode].get("variant") if cnode else "") or ""
    profile = info.get("profile") or (Path(config["profile_path"]).stem if config.get("profile_path") else "")
    duration = info.get("duration_s")
    if duration is None and pnode and "duration" in config["parameters"][pnode]:
        plant_p = config["parameters"][pnode]
        duration = int(round(plant_p["duration"] / h)) * h
    return BagRun(bag=bag, series=series, h=h, config=config, counts=counts, missing_steps=missing,
                  diverged=diverged or bool(info.get("diverged")), divergence=why or info.get("divergence"),
                  controller=str(controller), profile=str(profile),
                  duration_s=float(duration) if duration is not None else None)


def _step_size(config: Mapping[str, Any], stamps: list[int]) -> float:
    pnode = _find_node(config.get("parameters", {}), "plant")
    if pnode and isinstance(config["parameters"][pnode].get("step_size"), float):
        return float(config["parameters"][pnode]["step_size"])
    cnode = _find_node(config.get("parameters", {}), "controller")
    if cnode and isinstance(config["parameters"][cnode].get("control_period"), float):
        return float(config["parameters"][cnode]["control_period"])
    if config.get("profile_yaml"):
        try:
            from quad_rbf_ipid.safe_yaml import load_yaml_text     # the bag's text: bounded, no aliases

            d = load_yaml_text(config["profile_yaml"])
            return float(d["plant"]["ros__parameters"]["step_size"])
        except Exception:  # noqa: BLE001
            pass
    if len(stamps) > 1:
        d = np.diff(np.asarray(stamps, dtype=np.int64))
        return int(np.median(d)) / 1e9
    return 0.001


def topic_messages(bag: str | Path, topics: Iterable[str] | None = None) -> list[tuple[str, int, bytes]]:
    """(topic, log time ns, raw CDR) of ``bag`` in log-time order (all topics or the named ones)."""
    with bag_errors(bag):
        return _topic_messages(bag, topics)


def _topic_messages(bag: str | Path, topics: Iterable[str] | None) -> list[tuple[str, int, bytes]]:
    r = open_reader(bag)
    r.open()
    try:
        want = set(topics) if topics else None
        conns = [c for c in r.connections if want is None or c.topic in want]
        if not conns:
            return []
        return [(c.topic, ts, bytes(raw)) for c, ts, raw in r.messages(connections=conns)]
    finally:
        r.close()
