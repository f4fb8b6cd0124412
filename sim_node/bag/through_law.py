"""Replay a bag's odometry through a law, headless, and diff its commands against the recorded ones.

``quadsil replay BAG --through LAW``: the regression test a controller developer runs on a
recorded flight.  What it does, sample by sample, is what the ``controller`` node did
(:meth:`quad_rbf_ipid.controller_node.ControllerNode._on_odom` in lockstep):

1. every recorded ``odom`` message in log order, decoded from its raw CDR by the node's own codec
   (:class:`quad_rbf_ipid.messages.OdometryCodec`, yaw unwrapped against the previous sample);
2. the sample index from the stamp, ``k = stamp / h`` (the bag's ``/clock`` carries the same sim
   time), the law stepped at ``t = k h`` with ``samples = k - k_prev``; a stamp already seen (a
   re-sent sample) or one behind is not stepped again, as the node's SampleGuard does;
3. the law is a fresh :class:`quad_rbf_ipid.laws.controller.Controller` built from the controller's
   parameters recorded at start (``/quadsil/parameters``), with ``variant`` = LAW and the ``--set``
   overrides; a parameter changed live during the run (``/parameter_events``) is applied before
   the step the node's log says it was applied at ("parameters applied at step k = ..." on
   ``/rosout``), or, without that line, before the first sample at or after its log time;
4. its rotor speeds [rad/s] (and U) are compared with the recorded ``rotor_speeds`` of the same
   stamp (the first message per stamp: the law's answer) and ``controller/internals``.

The same law with the same parameters reproduces a lockstep bag's commands exactly (difference 0:
the same floating-point operations on the same inputs).  A realtime bag whose law took u(t-h) from
the plant's ``rotor_speeds/applied`` reports (``tde_feedback`` applied) is replayed with the law's own
memory, which is not what ran; the result says so.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from quad_rbf_ipid import CONTROL_AXES

ROTORS = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")
U_NAMES = tuple(f"U_{a}" for a in CONTROL_AXES)
#: a parameter that selects the law, not one of its settings (``--set`` may not change it)
LAW_KEY = "variant"
#: the controller node's log line of a live set it applied (quad_rbf_ipid.controller_node), k the step
APPLIED_RE = re.compile(r"parameters applied at step k = (\d+)")


@dataclass
class ReplayDiff:
    """What replaying a bag through a law gave, against what was recorded."""

    bag: Path
    law: str
    recorded_law: str
    overrides: dict[str, Any]
    h: float
    k: np.ndarray                        # sample indices replayed (N)
    recorded_w: np.ndarray               # N×4 [rad/s]; NaN where the bag has no command for that stamp
    replayed_w: np.ndarray               # N×4 [rad/s]
    recorded_u: np.ndarray | None        # N×4 (controller/internals U), None if not recorded
    replayed_u: np.ndarray               # N×4
    tolerance: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def diff_w(self) -> np.ndarray:
        return self.replayed_w - self.recorded_w

    def _abs_diff(self, rec: np.ndarray, rep: np.ndarray) -> np.ndarray:
        """|replayed - recorded| where the bag has the value; a non-finite replayed value against a
        recorded one is an infinite difference (a law that returns NaN is not "identical"); NaN where
        the bag has nothing to compare with."""
        d = np.abs(rep - rec)
        return np.where(np.isnan(rec), np.nan, np.where(np.isfinite(d), d, np.inf))

    def max_abs(self, which: str = "w") -> dict[str, float | None]:
        """Per rotor (``w``) or per control axis (``u``) max |replayed - recorded| over the samples both have
        (inf: the replay gave a non-finite value where the bag has one)."""
        rec, rep, names = ((self.recorded_w, self.replayed_w, ROTORS) if which == "w"
                           else (self.recorded_u, self.replayed_u, U_NAMES))
        if rec is None:
            return {n: None for n in names}
        d = self._abs_diff(rec, rep)
        return {n: (float(np.nanmax(d[:, i])) if (~np.isnan(d[:, i])).any() else None) for i, n in enumerate(names)}

    def first_difference(self) -> dict[str, Any] | None:
        """The first sample whose command differs by more than the tolerance (any rotor): k, t [s], the rotor,
        recorded and replayed values; None if every compared sample agrees (a NaN replayed against a
        recorded command is a difference)."""
        d = self._abs_diff(self.recorded_w, self.replayed_w)
        bad = np.nonzero(np.nan_to_num(d, nan=0.0).max(axis=1) > self.tolerance)[0] if d.size else np.array([], int)
        if bad.size == 0:
            return None
        i = int(bad[0])
        j = int(np.argmax(np.nan_to_num(d[i], nan=-1.0)))
        return {"index": i, "k": int(self.k[i]), "t": float(self.k[i] * self.h), "rotor": ROTORS[j],
                "recorded": float(self.recorded_w[i, j]), "replayed": float(self.replayed_w[i, j]),
                "difference": float(self.replayed_w[i, j] - self.recorded_w[i, j])}

    @property
    def compared(self) -> int:
        """Samples with a recorded command to compare against."""
        return int(np.isfinite(self.recorded_w).all(axis=1).sum())

    @property
    def identical(self) -> bool:
        return self.first_difference() is None

    def to_dict(self) -> dict[str, Any]:
        return {"bag": str(self.bag), "law": self.law, "recorded_law": self.recorded_law, "overrides": self.overrides,
                "h": self.h, "samples": int(self.k.size), "compared": self.compared, "tolerance": self.tolerance,
                "identical": self.identical, "max_abs_rotor_speeds": _json_numbers(self.max_abs("w")),
                "max_abs_u": _json_numbers(self.max_abs("u")),
                "first_difference": _json_numbers(self.first_difference()),
                "notes": self.notes}

    def format(self) -> str:
        """The table ``quadsil replay --through`` prints."""
        fd = self.first_difference()
        over = ", ".join(f"{k} = {v}" for k, v in self.overrides.items())
        lines = [f"replay of {self.bag} through {self.law}" + (f" ({over})" if over else "")
                 + f" (recorded: {self.recorded_law}): {self.k.size} samples, {self.compared} with a recorded command",
                 f"{'channel':<10} {'max |replayed - recorded|':>26}"]
        for n, v in {**self.max_abs("w"), **self.max_abs("u")}.items():
            unit = "rad/s" if n.startswith("rotor") else ("N" if n == "U_z" else "N·m")
            lines.append(f"{n:<10} {'-' if v is None else f'{v:.6g}':>26} {unit}")
        if fd is None:
            lines.append(f"identical: every command within {self.tolerance:g} rad/s of the recorded one")
        else:
            lines.append(f"first difference: sample k = {fd['k']} (t = {fd['t']:.3f} s), {fd['rotor']}: recorded "
                         f"{fd['recorded']:.12g}, replayed {fd['replayed']:.12g} "
                         f"(difference {fd['difference']:.3g} rad/s)")
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


# --------------------------------------------------------------------------- parameters
def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["ipid.kp=[9.0, 8.0, 8.0, 8.0]", "rbf.gamma=[1.0,1.0,1.0,1.0]"]`` -> validated controller parameters
    (values are YAML, checked against the controller's schema; ProfileError naming the key otherwise)."""
    from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, ProfileError, validate_section
    from quad_rbf_ipid.safe_yaml import load_yaml_text

    raw: dict[str, Any] = {}
    for it in items:
        name, sep, text = it.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ProfileError(f"--set expects NAME=VALUE (e.g. ipid.kp=[9.0, 8.0, 8.0, 8.0]), got {it[:60]!r}")
        if name == LAW_KEY:
            raise ProfileError("--set variant=...: name the law with --through instead")
        try:
            raw[name] = load_yaml_text(text)
        except Exception as exc:  # noqa: BLE001 - any YAML problem is one line
            raise ProfileError(f"--set {name}: cannot read {text[:40]!r} as a value ({exc})") from None
    return validate_section(raw, CONTROLLER_SCHEMA, path=None, node="controller")


def _controller_node(params: Mapping[str, Any]) -> str | None:
    return next((k for k in params if k == "/controller" or k.endswith("/controller")), None)


def _applied_steps(rosout: Sequence[tuple[str, str]]) -> list[tuple[int, str]]:
    """(k, text) of the controller's "parameters applied at step k = ..." log lines, in order."""
    out = []
    for name, msg in rosout:
        if name == "controller" or name.endswith(".controller"):
            m = APPLIED_RE.search(msg)
            if m:
                out.append((int(m.group(1)), msg))
    return out


def change_schedule(config: Mapping[str, Any], node: str, h: float,
                    applied: Sequence[tuple[int, str]] = ()) -> dict[int, dict[str, Any]]:
    """{k: {name: value}}: live parameter changes of ``node``, keyed by the sample before whose step
    they take effect (the node's "applied at step k" line when one names the parameter, else the
    first sample at or after the change's log time)."""
    from quad_rbf_ipid.profile import CONTROLLER_SCHEMA

    t0 = config.get("parameters_stamp_ns", {}).get(node)
    used = [False] * len(applied)
    out: dict[int, dict[str, Any]] = {}
    for ch in config.get("changes", []):
        if ch["node"] != node or ch["kind"] != "changed" or ch["name"] not in CONTROLLER_SCHEMA:
            continue
        if t0 is not None and ch["stamp_ns"] < t0:
            continue                      # older than the start snapshot, which holds it
        k = None
        for i, (ka, text) in enumerate(applied):
            if not used[i] and f"{ch['name']} = " in text and ka * h >= ch["t"] - h:
                k = ka
                break
        if k is None:
            k = int(np.ceil(ch["t"] / h - 1e-9))
        out.setdefault(k, {})[ch["name"]] = ch["value"]
    return out


# --------------------------------------------------------------------------- the replay
def _read(bag: Path):
    """(odom raw messages in log order, {stamp: first rotor_speeds raw}, {stamp: first internals raw}, rosout)."""
    from sim_node.bag.reader import open_reader, topic_suffix

    r = open_reader(bag)
    r.open()
    try:
        def conn(suffix):
            return [c for c in r.connections if topic_suffix(c.topic, suffix)][:1]

        odom, rot, ints = conn("odom"), conn("rotor_speeds"), conn("controller/internals")
        logs = [c for c in r.connections if c.topic == "/rosout"]
        if not odom:
            raise ValueError(f"{bag}: no odom topic to replay")
        if not rot:
            raise ValueError(f"{bag}: no rotor_speeds topic to compare against")
        ids = {c.id: name for cs, name in ((odom, "odom"), (rot, "rot"), (ints, "int")) for c in cs}
        odom_raw: list[bytes] = []
        rot_raw: dict[int, bytes] = {}
        int_raw: dict[int, bytes] = {}
        from quad_rbf_ipid.messages import decode_stamp

        for c, _ts, raw in r.messages(connections=odom + rot + ints):
            kind = ids[c.id]
            raw = bytes(raw)
            if kind == "odom":
                odom_raw.append(raw)
            else:
                (rot_raw if kind == "rot" else int_raw).setdefault(decode_stamp(raw), raw)
        rosout = []
        for c, _ts, raw in (r.messages(connections=logs) if logs else ()):
            m = r.deserialize(raw, c.msgtype)
            rosout.append((str(m.name), str(m.msg)))
    finally:
        r.close()
    return odom_raw, rot_raw, int_raw, rosout


@dataclass
class Prepared:
    """What a replay needs from the bag: the law's parameters, the samples to feed, the recorded answers."""

    bag: Path
    law: str
    recorded_law: str
    overrides: dict[str, Any]
    values: dict[str, Any]                       # validated controller parameters (ROS names), law included
    params: Any                                  # the same as ControllerParams (what the law starts with)
    h: float
    schedule: dict[int, dict[str, Any]]          # live changes: sample k -> {name: value}, applied before k
    samples: list[tuple[int, int, tuple[float, ...], bytes]]   # (k, stamp [ns], state, raw odom) to step
    rot_raw: dict[int, bytes]
    int_raw: dict[int, bytes]
    notes: list[str]

    def due(self, k: int, last_k: int | None) -> list[int]:
        """The live changes to apply before stepping sample ``k`` after ``last_k`` (None: the first sample),
        in sample order: those recorded at samples in (last_k, k]."""
        return sorted(kc for kc in self.schedule if kc <= k and (last_k is None or kc > last_k))


def u_rows(internals: Mapping[int, bytes], samples: Sequence[tuple[int, int, Any, Any]]) -> list[list[float]]:
    """U (the first four ``controller/internals`` values) of each sample's stamp in ``internals``
    (raw messages by stamp [ns]); NaN for a sample without one."""
    from quad_rbf_ipid.messages import LabelledCodec

    icodec = LabelledCodec(U_NAMES)
    nan4 = [float("nan")] * 4
    return [icodec.decode_list(internals[ns])[1][:4] if ns in internals else nan4 for _k, ns, *_ in samples]


def prepare(bag: str | Path, law: str | None = None, overrides: Mapping[str, Any] | None = None) -> Prepared:
    """Read ``bag``: the controller's recorded parameters with ``law`` and ``overrides``, the live-change
    schedule, and the odometry samples the node stepped (decoded as the node does, re-sent and
    malformed ones left out as the node leaves them out)."""
    from quad_rbf_ipid.messages import MalformedMessage, OdometryCodec, step_index, step_ns
    from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, controller_params, validate_section
    from sim_node.bag.reader import bag_errors, run_config
    from sim_node.experiments.compare import resolve_law

    bag = Path(bag)
    overrides = dict(overrides or {})
    with bag_errors(bag):
        config = run_config(bag)
        odom_raw, rot_raw, int_raw, rosout = _read(bag)
    node = _controller_node(config.get("parameters", {}))
    if node is None:
        raise ValueError(f"{bag}: no controller parameters recorded (/quadsil/parameters): "
                         "nothing to rebuild the law from")
    recorded = {k: v for k, v in config["parameters"][node].items() if k in CONTROLLER_SCHEMA}
    values = validate_section(recorded, CONTROLLER_SCHEMA, path=str(bag), node="controller")
    recorded_law = str(values.get(LAW_KEY, ""))
    law = resolve_law(law) if law else recorded_law
    values.update(overrides)
    values[LAW_KEY] = law
    params = controller_params(values)             # validates the whole set (ProfileError)
    h = params.h
    h_ns = step_ns(h)
    notes = []
    fb, mode = values.get("tde_feedback", "auto"), config["parameters"][node].get("mode", "lockstep")
    if fb == "applied" or (fb == "auto" and mode == "realtime"):
        notes.append("the recorded law took u(t-h) from the plant's rotor_speeds/applied reports (realtime); "
                     "this replay uses the law's own memory, so commands differ by design")
    schedule = change_schedule(config, node, h, _applied_steps(rosout))
    if schedule:
        notes.append("live parameter changes applied at samples " + ", ".join(
            f"k = {k} ({', '.join(ch)})" for k, ch in sorted(schedule.items())))
    codec = OdometryCodec()
    samples = []
    psi, last_k, malformed = None, None, 0
    for raw in odom_raw:
        try:
            ns, state = codec.decode(raw, psi)
        except MalformedMessage:
            malformed += 1
            continue
        k = step_index(ns, h_ns, strict=False)
        if last_k is not None and k <= last_k:
            continue                                   # a re-sent sample (or one behind): not stepped again
        psi, last_k = state[5], k
        samples.append((k, ns, state, raw))
    if malformed:
        notes.append(f"{malformed} malformed odometry message(s) skipped, as the node does")
    if samples and samples[0][0] > 0:
        notes.append(f"the bag starts at sample k = {samples[0][0]}: a controller joining a running plant takes "
                     "its first u(t-h) from the plant's report, this replay from its own (zero) memory")
    return Prepared(bag=bag, law=law, recorded_law=recorded_law, overrides=overrides, values=values,
                    params=params, h=h,
                    schedule=schedule, samples=samples, rot_raw=rot_raw, int_raw=int_raw, notes=notes)


def _json_numbers(d: dict[str, Any] | None) -> dict[str, Any] | None:
    """``d`` with non-finite floats as text ("inf", "nan"): strict JSON has no such numbers."""
    if d is None:
        return None
    return {k: (str(v) if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def diff(prep: Prepared, replayed_w: Sequence[Sequence[float]], replayed_u: Sequence[Sequence[float]], *,
         tolerance: float = 0.0) -> ReplayDiff:
    """The replayed commands (one row per sample of ``prep.samples``) against the recorded ones."""
    from quad_rbf_ipid.messages import RotorSpeedsCodec

    rcodec = RotorSpeedsCodec()
    w_rec = []
    for _k, ns, _state, _raw in prep.samples:
        rr = prep.rot_raw.get(ns)
        w_rec.append(rcodec.decode_speeds(rr)[1] if rr is not None else (np.nan,) * 4)
    u_rec = u_rows(prep.int_raw, prep.samples)
    n = len(prep.samples)
    return ReplayDiff(
        bag=prep.bag, law=prep.law, recorded_law=prep.recorded_law, overrides=prep.overrides, h=prep.h,
        k=np.asarray([s[0] for s in prep.samples], dtype=np.int64),
        recorded_w=np.asarray(w_rec, dtype=float).reshape(n, 4),
        replayed_w=np.asarray(replayed_w, dtype=float).reshape(n, 4),
        recorded_u=np.asarray(u_rec, dtype=float).reshape(n, 4) if prep.int_raw else None,
        replayed_u=np.asarray(replayed_u, dtype=float).reshape(n, 4), tolerance=float(tolerance),
        notes=list(prep.notes))


def replay_through(bag: str | Path, law: str | None = None, overrides: Mapping[str, Any] | None = None,
                   *, tolerance: float = 0.0) -> ReplayDiff:
    """Replay ``bag``'s odometry through ``law`` (default: the recorded one) with ``overrides``
    (validated controller parameters), headless, and diff the commands (see the module docstring)."""
    from quad_rbf_ipid.laws.contract import LawStepError
    from quad_rbf_ipid.laws.controller import Controller
    from quad_rbf_ipid.profile import controller_params

    prep = prepare(bag, law, overrides)
    values = dict(prep.values)
    ctl = Controller(prep.params)
    h = prep.h
    w_rep, u_rep = [], []
    last_k = None
    for k, _ns, state, _raw in prep.samples:
        for kc in prep.due(k, last_k):
            values.update(prep.schedule[kc])
            ctl.set_params(controller_params(values))
        try:
            w_rep.append(ctl.step(k * h, state, None, 1 if last_k is None else k - last_k))
        except LawStepError as exc:        # the law broke its contract: the rest is a difference (NaN)
            prep.notes.append(f"replay stopped at sample k = {k}: {exc}")
            break
        u_rep.append(ctl.u)
        last_k = k
    nan4 = (math.nan,) * 4
    w_rep += [nan4] * (len(prep.samples) - len(w_rep))
    u_rep += [nan4] * (len(prep.samples) - len(u_rep))
    return diff(prep, w_rep, u_rep, tolerance=tolerance)


# --------------------------------------------------------------------------- output
def write(d: ReplayDiff, out: str | Path, *, plot: bool = True) -> list[Path]:
    """OUT/replay.json (the numbers) and OUT/replay.png (recorded vs replayed rotor speeds, |difference|)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    made = [out / "replay.json"]
    made[0].write_text(json.dumps(d.to_dict(), indent=2) + "\n")
    if plot and d.k.size:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt

        t = d.k * d.h
        fd = d.first_difference()
        fig, axes = plt.subplots(4, 2, figsize=(12, 8), sharex=True)
        for i, name in enumerate(ROTORS):
            a, b = axes[i]
            a.plot(t, d.recorded_w[:, i], color="black", lw=1.0, label="recorded")
            a.plot(t, d.replayed_w[:, i], color="tab:blue", lw=0.8, ls="--", label=f"replayed ({d.law})")
            a.set_ylabel(f"{name} [rad/s]")
            diff = np.abs(d.diff_w[:, i])
            b.semilogy(t, np.where(diff > 0, diff, np.nan), color="tab:red", lw=0.8)
            b.set_ylabel("|Δ| [rad/s]")
            if fd is not None:
                b.axvline(fd["t"], color="grey", lw=0.6, ls=":")
            if i == 0:
                a.legend(fontsize=7, loc="upper right")
        axes[0][0].set_title("rotor speed commands")
        axes[0][1].set_title("|replayed - recorded| (empty: identical)"
                             + (f"; first at t = {fd['t']:.3f} s" if fd else ""))
        axes[-1][0].set_xlabel("t [s]")
        axes[-1][1].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / "replay.png", dpi=100)
        plt.close(fig)
        made.append(out / "replay.png")
    return made
