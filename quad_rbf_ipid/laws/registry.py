"""Finding laws: the ``quad_rbf_ipid.laws`` entry point group, or ``module:Class`` (doc/laws.md).

An installed distribution registers a law with (pyproject.toml)::

    [project.entry-points."quad_rbf_ipid.laws"]
    my_law = "my_package.my_law:MyLaw"

and ``variant: my_law`` (profile, ``-p variant:=my_law``, ``quadsil --controller my_law``) selects
it.  A class that is not registered is named ``module:Class`` (importable from ``sys.path``).  The
five built-in variants and the two peer baselines register in this package's own setup.py the same
way.  A broken entry point is reported once and skipped; a bad ``module:Class`` is a
:class:`LawError` naming what failed.
"""

from __future__ import annotations

import importlib
import re
import sys
from functools import lru_cache
from typing import Any

ENTRY_POINT_GROUP = "quad_rbf_ipid.laws"

#: This package's own registrations, used only when it runs from a source tree that was never
#: installed (no entry-point metadata); setup.py lists the same.
SOURCE_TREE_LAWS = {
    "proposed": "quad_rbf_ipid.laws.builtin:Proposed",
    "pid": "quad_rbf_ipid.laws.builtin:PIDBaseline",
    "ipid": "quad_rbf_ipid.laws.builtin:IPIDOnly",
    "ipid_rbf": "quad_rbf_ipid.laws.builtin:IPIDRBF",
    "robust_unfiltered": "quad_rbf_ipid.laws.builtin:RobustUnfiltered",
    "adrc": "quad_rbf_ipid.laws.adrc:ADRC",
    "px4_cascade": "quad_rbf_ipid.laws.px4_cascade:PX4Cascade",
}


class LawError(ValueError):
    """A law name that does not resolve, or a class that is not a law."""


@lru_cache(maxsize=1)
def registered() -> dict[str, str]:
    """Registered name → ``module:Class`` target, this package's first, then the others in name order."""
    from importlib.metadata import entry_points

    found: dict[str, str] = {}
    try:
        eps = list(entry_points(group=ENTRY_POINT_GROUP))
    except Exception:  # noqa: BLE001 - broken metadata: fall back to the source-tree list
        eps = []
    if not any(ep.name == "proposed" for ep in eps):
        found.update(SOURCE_TREE_LAWS)
    for ep in eps:
        if ep.name in found and found[ep.name] != ep.value:
            if ep.value.startswith("quad_rbf_ipid."):
                found[ep.name] = ep.value
            else:
                _warn(f"law {ep.name!r} is registered twice ({found[ep.name]} and {ep.value}); keeping the first")
            continue
        found.setdefault(ep.name, ep.value)
    own = [k for k in SOURCE_TREE_LAWS if k in found]
    return {**{k: found[k] for k in own}, **{k: found[k] for k in sorted(found) if k not in own}}


_WARNED: set[str] = set()


def _warn(msg: str) -> None:
    if msg not in _WARNED:
        _WARNED.add(msg)
        print(f"quad_rbf_ipid: {msg}", file=sys.stderr)


def names() -> tuple[str, ...]:
    """Registered law names (the built-in variants first)."""
    return tuple(registered())


_DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def _load(target: str, what: str) -> type:
    mod_name, sep, attr = target.partition(":")
    if not sep or not _DOTTED.fullmatch(mod_name) or not _DOTTED.fullmatch(attr):
        shown = target if len(target) <= 80 else target[:80] + "..."
        raise LawError(f"{what}: expected a registered law ({', '.join(names())}) or module:Class "
                       f"(dotted Python names), got {shown!r}")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # noqa: BLE001 - ImportError, or the module itself failing
        raise LawError(f"{what}: cannot import module {mod_name!r} ({type(exc).__name__}: {exc})") from None
    obj: Any = mod
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise LawError(f"{what}: module {mod_name!r} has no attribute {attr!r}")
    check_law_class(obj, what)
    return obj


def check_law_class(cls: Any, what: str = "law") -> None:
    """Raise :class:`LawError` unless ``cls`` looks like a law (a class with reset/step and a name)."""
    if not isinstance(cls, type):
        raise LawError(f"{what}: {cls!r} is not a class")
    missing = [m for m in ("reset", "step") if not callable(getattr(cls, m, None))]
    if missing:
        raise LawError(f"{what}: {cls.__qualname__} is not a law (no {', '.join(missing)}(); "
                       "see quad_rbf_ipid.laws.interface.Law)")
    prefix = getattr(cls, "name", "")
    if not isinstance(prefix, str) or not prefix.isidentifier():
        raise LawError(f"{what}: {cls.__qualname__}.name must be an identifier (its parameter prefix), "
                       f"got {prefix!r}")


@lru_cache(maxsize=None)
def resolve(name: str) -> type:
    """The law class of a registered name or ``module:Class``; :class:`LawError` otherwise."""
    if not isinstance(name, str) or not name:
        raise LawError(f"expected a law name, got {name!r}")
    reg = registered()
    if name in reg:
        return _load(reg[name], f"law {name!r} (entry point {reg[name]})")
    shown = name if len(name) <= 80 else name[:80] + "..."
    if ":" in name:
        return _load(name, f"law {shown!r}")
    raise LawError(f"unknown law {shown!r}: expected a registered law ({', '.join(reg)}) or module:Class")


def is_law_name(name: str) -> bool:
    try:
        resolve(name)
    except LawError:
        return False
    return True


def loadable() -> dict[str, type]:
    """Every registered law that loads (a broken registration is reported once and left out)."""
    out = {}
    for n in registered():
        try:
            out[n] = resolve(n)
        except LawError as exc:
            _warn(f"skipping {exc}")
    return out
