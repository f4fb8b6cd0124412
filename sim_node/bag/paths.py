"""Output-path containment: a node's output paths stay inside the run directory.

Nodes started by ``quadsil run`` get a ``run_dir`` parameter; every output
path they are given (bag directory, summary, sample log) must resolve, after
``..`` and symbolic links, to a location inside it.  An empty ``run_dir``
means no restriction (a user running a node by hand).
"""

from __future__ import annotations

import os
from pathlib import Path


def check_inside(path: str | os.PathLike, run_dir: str | os.PathLike, what: str = "path") -> Path:
    """``path`` resolved; ValueError naming both paths if it would leave ``run_dir``."""
    p = Path(path).expanduser()
    if not str(run_dir):
        return p
    root = Path(run_dir).expanduser().resolve()
    resolved = (p if p.is_absolute() else Path.cwd() / p).resolve()
    if resolved != root and root not in resolved.parents:
        raise ValueError(f"{what} {str(path)!r} resolves to {resolved}, outside the run directory {root}")
    return p
