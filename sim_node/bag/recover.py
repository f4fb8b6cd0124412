"""Repair a bag whose recorder died (SIGKILL, power loss, full disk): ``quadsil bag-recover BAG``.

A recorder killed mid-run leaves ``BAG/BAG.mcap`` without its summary and
footer (and often a half-written last chunk) and no ``metadata.yaml``; neither
rosbags nor the ``mcap`` reader opens that.  :func:`recover` does what
``ros2 bag reindex`` does for the metadata and also repairs the MCAP file:

1. scan the file record by record from the start (:func:`scan_mcap`), keeping
   every Schema and Channel and every Message of every *complete* chunk (or top
   level), stopping at the first record that is cut short or does not decode;
2. write a new, complete MCAP file with the same connections (definitions,
   hashes, QoS) and messages in their original order, via the same writer as
   the recorder, plus a fresh ``metadata.yaml`` (counts, times, topics;
   custom_data rebuilt from the recorder's ``/quadsil/*`` topics);
3. swap it in: the original is kept as ``BAG/<name>.mcap.truncated`` only with
   ``keep_original``.

Everything up to the last flushed chunk survives; the recorder flushes a
chunk every 0.25 s (wall) or 0.25 s of sim time (see
:mod:`sim_node.bag.storage`).  A bag that is already complete is left alone
(``status == "ok"``); a complete MCAP without metadata.yaml gets only its
metadata rewritten (``status == "reindexed"``).

Damage (a flipped bit, a broken disk block): the writer stores CRC-32s (see
:mod:`sim_node.bag.integrity`).  A bag whose data section, summary or
metadata.yaml does not check out is rewritten too (``status == "repaired"``):
a Chunk whose records fail their CRC (or do not decompress) is dropped and the
scan goes on with the next record, so only the damaged chunks' messages are
lost; schemas and channels come from the summary when its CRC holds.  The
dropped chunks (byte offset, time range, why) are listed in
``custom_data["quadsil.recovered"]`` and in the result, so a report of the
repaired bag can say what it lacks.
"""

from __future__ import annotations

import json
import mmap
import os
import shutil
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim_node.bag import (CD_PARAMETERS, CD_PROFILE_YAML, CD_RECOVERED, CD_RUN_INFO, PARAMETERS_TOPIC, PROFILE_TOPIC,
                          RUN_INFO_TOPIC)
from sim_node.bag.integrity import BagDamaged, BagError, mcap_damage, metadata_damage

MAGIC = b"\x89MCAP0\r\n"
_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")
_U16 = struct.Struct("<H")
_REC = struct.Struct("<BQ")


class RecoverError(BagError):
    """The bag cannot be recovered (not an MCAP bag, no schema, ...)."""


#: MCAP record opcodes (a scan that meets anything else has lost the record framing)
KNOWN_OPCODES = frozenset(range(0x01, 0x11))


@dataclass
class Scan:
    """What :func:`scan_mcap` found."""

    path: Path
    size: int
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)     # id -> name, encoding, data
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)  # id -> schema, topic,..
    messages: list[tuple[int, int, int, bytes]] = field(default_factory=list)     # channel, log, publish, data
    complete: bool = False           # footer found after a well-formed file
    valid_end: int = 0               # offset after the last record that was kept
    stop_reason: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)   # MCAP metadata records
    damaged_chunks: list[dict[str, Any]] = field(default_factory=list)  # {byte, t0_ns, t1_ns, why}, skipped
    data_crc_ok: bool | None = None  # Data End's CRC: matches / does not / absent (0) or no Data End
    summary_schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    summary_channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    summary_ok: bool = False         # footer's summary CRC matches (non-zero)


def _string(buf, off: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    return bytes(buf[off:off + n]).decode(), off + n


def _map(buf, off: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    end = off + n
    out = {}
    while off < end:
        k, off = _string(buf, off)
        v, off = _string(buf, off)
        out[k] = v
    return out, end


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            import zstandard

            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except ImportError:  # pragma: no cover
            from backports import zstd

            return zstd.decompress(data)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _records(buf, off: int, end: int):
    """Yield (opcode, content start, content end) of records in buf[off:end]; stop on a cut record."""
    while off + 9 <= end:
        op, n = _REC.unpack_from(buf, off)
        start = off + 9
        if start + n > end:
            return
        yield op, start, start + n
        off = start + n


def scan_mcap(path: str | os.PathLike) -> Scan:
    """Read an MCAP file as far as it is intact."""
    path = Path(path)
    size = path.stat().st_size
    scan = Scan(path=path, size=size)
    if size < len(MAGIC):
        scan.stop_reason = "file shorter than the MCAP magic"
        return scan
    with path.open("rb") as f:
        buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            if bytes(buf[:8]) != MAGIC:
                raise RecoverError(f"{path}: not an MCAP file (bad magic)")
            _scan_records(buf, scan)
        finally:
            buf.close()
    return scan


def _scan_records(buf, scan: Scan) -> None:
    import zlib

    size = scan.size
    off = 8
    scan.valid_end = off
    in_summary = False
    while True:
        if off + 9 > size:
            scan.stop_reason = f"truncated record header at byte {off}" if off < size else "end of file without footer"
            break
        op, n = _REC.unpack_from(buf, off)
        start, end = off + 9, off + 9 + n
        if op not in KNOWN_OPCODES:
            scan.stop_reason = f"unknown record 0x{op:02x} at byte {off} (damaged framing)"
            break
        if end > size:
            scan.stop_reason = f"record 0x{op:02x} at byte {off} cut short ({size - start} of {n} bytes)"
            break
        try:
            if op == 0x02:                                   # footer
                scan.complete = end + 8 <= size and bytes(buf[end:end + 8]) == MAGIC
                scan.valid_end = end + 8 if scan.complete else end
                scan.stop_reason = "footer" if scan.complete else "footer without closing magic"
                if n == 20:
                    s0, _so, crc = struct.unpack_from("<QQI", buf, start)
                    scan.summary_ok = bool(crc) and in_summary and s0 > 0 and \
                        zlib.crc32(buf[s0:start + 16]) == crc
                break
            if op == 0x0F and n >= 4:                        # data end
                (crc,) = _U32.unpack_from(buf, start)
                scan.data_crc_ok = None if crc == 0 else zlib.crc32(buf[:off]) == crc
                in_summary = True
            elif op == 0x06 and not in_summary:              # chunk
                _scan_chunk(buf, off, start, end, scan)
            elif in_summary:
                _scan_top(buf, op, start, end, scan, summary=True)
            else:
                _scan_top(buf, op, start, end, scan)
        except (struct.error, ValueError, UnicodeDecodeError, RecoverError) as exc:
            scan.stop_reason = f"record 0x{op:02x} at byte {off} does not decode: {exc}"
            break
        off = end
        scan.valid_end = off
    if scan.summary_ok:     # the summary's schemas and channels are checked; the data section's may not be
        scan.schemas.update(scan.summary_schemas)
        scan.channels = {cid: ch for cid, ch in scan.summary_channels.items()}


def _scan_top(buf, op: int, start: int, end: int, scan: Scan, *, into: list | None = None,
              summary: bool = False) -> None:
    if op == 0x03:                                           # schema
        (sid,) = _U16.unpack_from(buf, start)
        name, o = _string(buf, start + 2)
        enc, o = _string(buf, o)
        (n,) = _U32.unpack_from(buf, o)
        (scan.summary_schemas if summary else scan.schemas)[sid] = (name, enc, bytes(buf[o + 4:o + 4 + n]))
    elif op == 0x04:                                         # channel
        cid, sid = struct.unpack_from("<HH", buf, start)
        topic, o = _string(buf, start + 4)
        enc, o = _string(buf, o)
        meta, o = _map(buf, o)
        (scan.summary_channels if summary else scan.channels)[cid] = (sid, topic, enc, meta)
    elif summary:
        return                                               # chunk indexes, statistics, ...: not needed
    elif op == 0x05:                                         # message
        cid, _seq, log, pub = struct.unpack_from("<HIQQ", buf, start)
        (into if into is not None else scan.messages).append((cid, log, pub, bytes(buf[start + 22:end])))
    elif op == 0x0C:                                         # metadata
        name, o = _string(buf, start)
        meta, _ = _map(buf, o)
        scan.metadata[name] = meta


def _scan_chunk(buf, rec_off: int, start: int, end: int, scan: Scan) -> None:
    """Messages of one Chunk record; a chunk that fails its CRC or does not decompress is skipped
    (listed in ``scan.damaged_chunks``): its record length is intact, so the scan goes on."""
    import zlib

    t0, t1, usize, crc = struct.unpack_from("<QQQI", buf, start)
    try:
        comp, o = _string(buf, start + 28)
        (clen,) = _U64.unpack_from(buf, o)
        o += 8
        if o + clen > end:
            raise ValueError("chunk records exceed the chunk")
        if usize > 1 << 31:
            raise ValueError(f"implausible uncompressed size {usize}")
        data = _decompress(bytes(buf[o:o + clen]), comp, usize)
        if len(data) != usize:
            raise ValueError(f"decompressed to {len(data)} bytes, expected {usize}")
        if crc and zlib.crc32(data) != crc:
            raise ValueError("records fail the chunk CRC")
        msgs: list = []
        for op, s, e in _records(data, 0, len(data)):
            _scan_top(data, op, s, e, scan, into=msgs)
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own types; any failure = damaged chunk
        scan.damaged_chunks.append({"byte": rec_off, "t0_ns": t0, "t1_ns": t1,
                                    "why": " ".join(str(exc).split())[:120] or type(exc).__name__})
        return
    scan.messages.extend(msgs)


# --------------------------------------------------------------------------- health
def bag_files(bag: Path) -> list[Path]:
    return sorted(p for p in Path(bag).glob("*.mcap") if p.is_file())


def needs_recovery(bag: str | os.PathLike) -> str | None:
    """Why ``bag`` is not readable as it is (missing metadata, MCAP without footer), or None."""
    bag = Path(bag)
    if not bag.is_dir():
        return f"{bag}: not a bag directory"
    files = bag_files(bag)
    if not files:
        return f"{bag}: no .mcap file"
    for f in files:
        if not _has_footer(f):
            return f"{f.name}: no MCAP footer (writer did not close it)"
    if not (bag / "metadata.yaml").is_file():
        return "metadata.yaml missing"
    return None


def damage(bag: str | os.PathLike) -> str | None:
    """Why a bag that :func:`needs_recovery` finds complete is still not trustworthy: a checksum or
    structure failure in its MCAP file (:func:`sim_node.bag.integrity.mcap_damage`) or an unusable
    metadata.yaml; None if it is intact."""
    bag = Path(bag)
    for f in bag_files(bag):
        why = mcap_damage(f)
        if why:
            return why
    return metadata_damage(bag)


def _has_footer(path: Path) -> bool:
    size = path.stat().st_size
    if size < 8 + 9 + 20 + 8:
        return False
    with path.open("rb") as f:
        f.seek(size - 8)
        if f.read(8) != MAGIC:
            return False
        f.seek(size - 8 - 29)
        op = f.read(1)
        return op == b"\x02"


# --------------------------------------------------------------------------- recover
@dataclass
class RecoverResult:
    bag: Path
    status: str                      # ok | reindexed | recovered | repaired
    messages: int = 0
    dropped_bytes: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    last_stamp_ns: int | None = None
    reason: str = ""
    damaged_chunks: list[dict[str, Any]] = field(default_factory=list)

    def describe(self) -> str:
        if self.status == "ok":
            return f"{self.bag}: complete, checksums match, nothing to do"
        last = "-" if self.last_stamp_ns is None else f"{self.last_stamp_ns / 1e9:.3f} s"
        lost = ""
        if self.damaged_chunks:
            spans = ", ".join(f"{c['t0_ns'] / 1e9:.3f}-{c['t1_ns'] / 1e9:.3f} s" for c in self.damaged_chunks[:5])
            more = f" and {len(self.damaged_chunks) - 5} more" if len(self.damaged_chunks) > 5 else ""
            lost = f"{len(self.damaged_chunks)} damaged chunk(s) dropped ({spans}{more}), "
        return (f"{self.bag}: {self.status} ({self.reason}); {lost}{self.messages} messages kept, last at {last}, "
                f"{self.dropped_bytes} trailing bytes dropped: "
                + ", ".join(f"{k} {v}" for k, v in self.counts.items()))


def recover(bag: str | os.PathLike, *, keep_original: bool = False, force: bool = False) -> RecoverResult:
    """Make ``bag`` readable (see the module docstring).  Raises RecoverError if impossible."""
    bag = Path(bag)
    why = needs_recovery(bag)
    if why is None:
        why = damage(bag)
        damaged = why is not None
    else:
        damaged = False
    if why is None and not force:
        return RecoverResult(bag=bag, status="ok")
    files = bag_files(bag)
    if not files:
        raise RecoverError(why or f"{bag}: no .mcap file")
    if len(files) > 1:
        raise RecoverError(f"{bag}: {len(files)} .mcap files; only single-file bags are supported")
    src = files[0]
    scan = scan_mcap(src)
    if not scan.channels:
        raise RecoverError(f"{src}: no channel survived ({scan.stop_reason}); nothing to recover")
    repaired = damaged and (bool(scan.damaged_chunks) or scan.data_crc_ok is False or not scan.complete)
    status = "repaired" if repaired or scan.damaged_chunks else "reindexed" if scan.complete else "recovered"
    try:
        result = _rewrite(bag, src, scan, keep_original=keep_original and status != "reindexed")
    except (OSError, BagError):
        raise
    except Exception as exc:  # noqa: BLE001 - whatever the kept records make the writer raise: one line
        raise RecoverError(f"{src}: cannot rewrite what was kept ({type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:160]})") from None
    result.status = status
    result.reason = why or "forced"
    result.damaged_chunks = list(scan.damaged_chunks)
    return result


def _custom_data(scan: Scan, previous: dict[str, str] | None) -> dict[str, str]:
    from sim_node.bag.storage import typestore

    out = dict(previous or {})
    ts = typestore()
    by_topic = {cid: ch[1] for cid, ch in scan.channels.items()}
    params: dict[str, Any] = {}
    for cid, _log, _pub, data in scan.messages:
        topic = by_topic.get(cid)
        if topic not in (PROFILE_TOPIC, PARAMETERS_TOPIC, RUN_INFO_TOPIC):
            continue
        try:
            text = ts.deserialize_cdr(data, "std_msgs/msg/String").data
        except Exception:  # noqa: BLE001
            continue
        if topic == PROFILE_TOPIC:
            out.setdefault(CD_PROFILE_YAML, text)
        elif topic == RUN_INFO_TOPIC:
            out.setdefault(CD_RUN_INFO, text)
        else:
            try:
                d = json.loads(text)
                params[d["node"]] = d["parameters"]
            except (ValueError, KeyError, TypeError):
                pass
    if params and CD_PARAMETERS not in out:
        out[CD_PARAMETERS] = json.dumps(params, sort_keys=True)
    return out


def _rewrite(bag: Path, src: Path, scan: Scan, *, keep_original: bool) -> RecoverResult:
    from rosbags.rosbag2.metadata import parse_qos
    from ruamel.yaml import YAML

    from sim_node.bag.storage import BagWriter, typestore

    previous = None
    meta_path = bag / "metadata.yaml"
    compression = "zstd"
    if meta_path.is_file():
        try:
            if metadata_damage(bag) is None:     # a damaged metadata.yaml is rebuilt, not trusted
                info = YAML(typ="safe").load(meta_path.read_text())["rosbag2_bagfile_information"]
                previous = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()} or None
        except Exception:  # noqa: BLE001
            previous = None
    custom = _custom_data(scan, previous)
    custom[CD_RECOVERED] = json.dumps({"from": src.name, "stop_reason": scan.stop_reason,
                                       "kept_bytes": scan.valid_end, "file_bytes": scan.size,
                                       "damaged_chunks": scan.damaged_chunks})
    tmp_root = Path(tempfile.mkdtemp(prefix=".recover-", dir=bag.parent))
    try:
        out_bag = tmp_root / bag.name
        w = BagWriter(out_bag, compression=compression, chunk_bytes=1 << 20, chunk_span_s=1e9, flush_period_s=1e9)
        w.open()
        conns = {}
        ts = typestore()
        for cid in sorted(scan.channels):
            sid, topic, enc, meta = scan.channels[cid]
            name, _senc, sdata = scan.schemas.get(sid, ("", "", b""))
            if not name:
                continue
            qos = []
            if meta.get("offered_qos_profiles"):
                try:
                    qos = parse_qos(meta["offered_qos_profiles"])
                except Exception:  # noqa: BLE001
                    qos = []
            try:
                rihs = ts.hash_rihs01(name)
            except Exception:  # noqa: BLE001
                rihs = "RIHS01_" + "0" * 64
            conns[cid] = w.add_connection(topic, name, msgdef=sdata.decode(), rihs01=rihs,
                                          serialization_format=enc or "cdr", offered_qos_profiles=qos)
        counts: dict[str, int] = {}
        last = None
        n = 0
        for cid, log, _pub, data in scan.messages:
            c = conns.get(cid)
            if c is None:
                continue
            w.write(c, log, data)
            counts[c.topic] = counts.get(c.topic, 0) + 1
            n += 1
            if c.topic not in (PROFILE_TOPIC, PARAMETERS_TOPIC, RUN_INFO_TOPIC):
                last = log if last is None else max(last, log)
        for k, v in custom.items():
            w.set_custom_data(k, v)
        w.close()
        new_mcap = out_bag / f"{bag.name}.mcap"
        if keep_original:
            os.replace(src, src.with_name(src.name + ".truncated"))
        os.replace(new_mcap, bag / f"{bag.name}.mcap")
        if src.name != f"{bag.name}.mcap" and src.exists():
            src.unlink()
        os.replace(out_bag / "metadata.yaml", bag / "metadata.yaml")
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return RecoverResult(bag=bag, status="recovered", messages=n, dropped_bytes=scan.size - scan.valid_end,
                         counts=counts, last_stamp_ns=last)


def ensure_readable(bag: str | os.PathLike, *, quiet: bool = False) -> RecoverResult | None:
    """Recover ``bag`` if a killed writer left it unfinished (printing a note on stderr); None if it
    was complete.  A bag that is complete but damaged (checksums, metadata.yaml) is not changed:
    :class:`BagDamaged` says so and points at ``quadsil bag-recover``, which keeps the intact part."""
    import sys

    why = needs_recovery(bag)
    res = None
    if why is not None:
        res = recover(bag)
        if not quiet:
            print(f"note: {res.describe()}", file=sys.stderr)
    bad = damage(bag)
    if bad is not None:
        raise BagDamaged(f"{bag}: damaged: {bad}; `quadsil bag-recover {bag}` keeps the intact part")
    return res
