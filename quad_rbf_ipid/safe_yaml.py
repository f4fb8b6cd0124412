"""A YAML loader for untrusted parameter files: bounded, strict, no surprises.

``yaml.safe_load`` is safe against code execution but not against hostile or
unlucky input: a 1 KB alias bomb expands to gigabytes, a 50 MB list is
parsed whole, deep nesting overflows the stack, duplicate keys silently keep
the last value, and a binary or latin-1 file fails with a decoder traceback.
:func:`load_yaml_bytes` / :func:`load_yaml_file` refuse all of these with
:class:`YamlLimitError` (a ``ValueError``) whose message says what is wrong
and where (line numbers):

* size: at most :data:`MAX_BYTES` (checked before reading the file);
* encoding: UTF-8 only (a NUL byte means "binary file"; an undecodable byte is
  named with its offset);
* anchors and aliases (``&a`` / ``*a``) and merge keys (``<<``) are rejected:
  the ROS 2 parameter parser (rcl_yaml_param_parser) refuses them, so a
  profile using them could pass here and fail in a node;
* nesting depth at most :data:`MAX_DEPTH`, at most :data:`MAX_NODES` nodes;
* duplicate mapping keys are errors.

Only the standard YAML 1.1 safe tags are constructed (``SafeLoader``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

#: largest parameter file accepted [bytes] (the shipped profiles are ~3 KB)
MAX_BYTES = 1 << 20
#: deepest nesting of mappings/sequences accepted
MAX_DEPTH = 32
#: most YAML nodes (scalars, sequences, mappings) accepted
MAX_NODES = 200_000


class YamlLimitError(ValueError):
    """A YAML document is refused (too big, too deep, not UTF-8, anchors, duplicate keys, syntax)."""


def _where(mark: Any) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "?"


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader without anchors/aliases/merge keys/duplicate keys, with depth and node limits."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102 - yaml.composer hook
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise YamlLimitError(f"{_where(event.start_mark)}: YAML alias *{event.anchor} is not supported "
                                 "(ROS parameter files cannot use anchors or aliases; write the values out)")
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise YamlLimitError(f"{_where(event.start_mark)}: YAML anchor &{anchor} is not supported "
                                 "(ROS parameter files cannot use anchors or aliases; write the values out)")
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise YamlLimitError(f"{_where(event.start_mark)}: more than {MAX_NODES} YAML nodes")
        nested = isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent))
        if nested:
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise YamlLimitError(f"{_where(event.start_mark)}: nested deeper than {MAX_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            if nested:
                self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # noqa: D102 - constructor hook
        seen: dict[Any, Any] = {}
        for key_node, _value in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise YamlLimitError(f"{_where(key_node.start_mark)}: YAML merge key '<<' is not supported")
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise YamlLimitError(f"{_where(key_node.start_mark)}: a mapping key must be a scalar") from None
            if key in seen:
                raise YamlLimitError(f"{_where(key_node.start_mark)}: duplicate key {_short(key)} "
                                     f"(first at {_where(seen[key])})")
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


def _short(v: Any, n: int = 60) -> str:
    s = repr(v)
    return s if len(s) <= n else s[:n] + "..."


_NUL = bytes(1)


def decode_text(data: bytes) -> str:
    """``data`` as UTF-8 text; :class:`YamlLimitError` naming a binary or non-UTF-8 file."""
    if b"\x00" in data:
        raise YamlLimitError(f"binary file (NUL byte at offset {data.index(_NUL)}), not a YAML text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlLimitError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}; "
                             "a latin-1 or other 8-bit file? save it as UTF-8)") from None


def load_yaml_text(text: str) -> Any:
    """Parse one YAML document with the limits of this module."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise YamlLimitError(f"larger than {MAX_BYTES} bytes")
    loader = _StrictLoader(text)
    try:
        return loader.get_single_data()
    except YamlLimitError:
        raise
    except yaml.YAMLError as exc:
        raise YamlLimitError("not valid YAML: " + " ".join(str(exc).split())) from None
    except RecursionError:
        raise YamlLimitError(f"nested too deeply (more than {MAX_DEPTH} levels)") from None
    finally:
        loader.dispose()


def load_yaml_bytes(data: bytes) -> Any:
    """Decode (UTF-8 only) and parse ``data``."""
    if len(data) > MAX_BYTES:
        raise YamlLimitError(f"larger than {MAX_BYTES} bytes ({len(data)} bytes)")
    return load_yaml_text(decode_text(data))


def load_yaml_file(path: str | os.PathLike) -> Any:
    """Read and parse ``path``; the size is checked before reading. OSError passes through."""
    p = Path(path)
    size = p.stat().st_size
    if size > MAX_BYTES:
        raise YamlLimitError(f"larger than {MAX_BYTES} bytes ({size} bytes); not a parameter file?")
    with p.open("rb") as f:
        data = f.read(MAX_BYTES + 1)
    return load_yaml_bytes(data)
