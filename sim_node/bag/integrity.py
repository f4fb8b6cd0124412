"""Is a bag intact?  Checksums, structure and metadata, checked before anything is read.

Our writer (:mod:`sim_node.bag.storage`) stores three kinds of CRC-32 in the
MCAP file: per Chunk (its uncompressed records), in the Data End record (every
byte of the data section, magic included) and in the Footer (the summary
section).  :func:`mcap_damage` checks the last two in one pass over the file's
bytes (a flipped bit anywhere before the footer is found, no decompression
needed); :func:`bag_damage` adds ``metadata.yaml``.  Chunk CRCs are what
:mod:`sim_node.bag.recover` uses to tell the damaged chunks from the intact
ones.

Errors: :class:`BagError` (a ``ValueError``) is *the* one clear error of every
bag reader of ours: one line, naming the file and what is wrong, and what to do;
:class:`BagDamaged` is the case "the bytes do not match their checksums".

A file written before checksums existed (every CRC 0) passes unchecked, as the
MCAP spec allows (0 = "not computed").
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
#: a Footer record (opcode, length, summary_start, summary_offset_start, summary_crc) + closing magic
FOOTER_LEN = 1 + 8 + 8 + 8 + 4
#: a Data End record (opcode, length, data_section_crc)
DATA_END_LEN = 1 + 8 + 4
#: metadata.yaml larger than this is refused (ours are a few KB to a few 100 KB)
MAX_METADATA_BYTES = 64 << 20


class BagError(ValueError):
    """A bag cannot be read as it is; the message is one line naming the file and the problem."""


class BagDamaged(BagError):
    """A bag's bytes do not match their checksums (or its structure is broken)."""


def mcap_damage(path: str | os.PathLike) -> str | None:
    """Why the complete MCAP file ``path`` is damaged (checksum or structure), or None if intact.

    Call it on a file that has a footer (see :func:`sim_node.bag.recover.needs_recovery`).
    """
    p = Path(path)
    size = p.stat().st_size
    if size < len(MAGIC) + DATA_END_LEN + FOOTER_LEN + len(MAGIC):
        return f"{p.name}: {size} bytes, too short for an MCAP file"
    with p.open("rb") as f:
        buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        view = memoryview(buf)
        try:
            return _damage(p.name, view, size)
        finally:
            view.release()
            buf.close()


def _damage(name: str, buf: memoryview, size: int) -> str | None:
    if bytes(buf[:8]) != MAGIC:
        return f"{name}: not an MCAP file (bad magic)"
    if bytes(buf[size - 8:]) != MAGIC:
        return f"{name}: no closing magic"
    foot = size - 8 - FOOTER_LEN
    op, n, summary_start, summary_offset_start, summary_crc = struct.unpack_from("<BQQQI", buf, foot)
    if op != 0x02 or n != 20:
        return f"{name}: footer record damaged"
    if summary_start == 0:
        return f"{name}: no summary section (not written by quadsil's recorder)"
    if not len(MAGIC) + DATA_END_LEN <= summary_start <= foot or not (
            summary_offset_start == 0 or summary_start <= summary_offset_start <= foot):
        return f"{name}: footer offsets point outside the file (summary at byte {summary_start})"
    if summary_crc and zlib.crc32(buf[summary_start:foot + 1 + 8 + 8 + 8]) != summary_crc:
        return f"{name}: summary section (bytes {summary_start}-{foot}) fails its CRC"
    de = summary_start - DATA_END_LEN
    op, n, data_crc = struct.unpack_from("<BQI", buf, de)
    if op != 0x0F or n != 4:
        return f"{name}: no Data End record before the summary (byte {de})"
    if data_crc and zlib.crc32(buf[:de]) != data_crc:
        return f"{name}: data section (bytes 0-{de}) fails its CRC"
    return None


def metadata_damage(bag: str | os.PathLike) -> str | None:
    """Why ``BAG/metadata.yaml`` is unusable (missing, empty, not YAML, not rosbag2 metadata), or None."""
    p = Path(bag) / "metadata.yaml"
    if not p.is_file():
        return "metadata.yaml missing"
    size = p.stat().st_size
    if size == 0:
        return "metadata.yaml is empty"
    if size > MAX_METADATA_BYTES:
        return f"metadata.yaml is {size} bytes (more than {MAX_METADATA_BYTES})"
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        text = p.read_bytes().decode("utf-8")
        info = yaml.load(text, Loader=loader)
    except (UnicodeDecodeError, yaml.YAMLError, RecursionError) as exc:
        first = " ".join(str(exc).split())[:120]
        return f"metadata.yaml is not valid YAML ({type(exc).__name__}: {first})"
    info = info.get("rosbag2_bagfile_information") if isinstance(info, dict) else None
    if not isinstance(info, dict):
        return "metadata.yaml has no rosbag2_bagfile_information mapping"
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files) or not files:
        return "metadata.yaml: relative_file_paths is not a list of file names"
    for f in files:
        if Path(f).name != f:
            return f"metadata.yaml names {f!r}, not a file name inside the bag"
        if not (Path(bag) / f).is_file():
            return f"metadata.yaml names {f}, which is missing"
    if not isinstance(info.get("topics_with_message_count"), list):
        return "metadata.yaml: topics_with_message_count is not a list"
    if not isinstance(info.get("custom_data", {}) or {}, dict):
        return "metadata.yaml: custom_data is not a mapping"
    return None
