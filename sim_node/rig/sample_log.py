"""The plant node's sample log: what it integrated and what the controller said, per 1 ms step.

Rows go into arrays allocated once for the whole run (the step count is
known before step 0), not into growing lists of tuples.  That matters for
the realtime loop: a list that gains a few tuples or lists per step gives
Python's cyclic garbage collector ever more live objects to traverse, and
the plant's full collections grew to 25-60 ms within a 10 s run (each one a
burst of late samples).  Float arrays are not traversed at all.

The arrays come out in the runner's time-series layout (t, state,
rotor_speeds, command_k and, when the controller published them, ref, x_d,
x_d_dot, x_d_dd and the law's signals: u, u_raw, e, e_dot and, for the I-PID laws, dH, eps, eps_f,
rho, W; sim_node.experiments.series).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from quad_rbf_ipid.messages import split_labelled, union_labels
from sim_node.experiments import series as layout


class _Rows:
    """Rows of ``width`` floats indexed by step, NaN until set; grows if a step lies past the end."""

    def __init__(self, n: int, width: int) -> None:
        self.values = np.full((max(n, 1), width), np.nan)
        self.seen = np.zeros(max(n, 1), dtype=bool)
        self.count = 0          # distinct steps set

    def set(self, k: int, row: Sequence[float]) -> None:
        if k < 0:
            return
        if k >= len(self.seen):
            grow = max(k + 1, 2 * len(self.seen))
            self.values = np.concatenate([self.values, np.full((grow - len(self.seen), self.values.shape[1]),
                                                               np.nan)])
            self.seen = np.concatenate([self.seen, np.zeros(grow - len(self.seen), dtype=bool)])
        self.values[k] = row
        if not self.seen[k]:
            self.seen[k] = True
            self.count += 1


class SampleLog:
    """Per-step rows of one plant run.

    n_steps: the planned number of steps (arrays grow past it if needed);
    reference_width: values per ``controller/reference`` sample.
    """

    def __init__(self, n_steps: int, reference_width: int) -> None:
        self.n = 0                                   # integrated steps logged
        self._state = np.empty((max(n_steps, 1), layout.STATE_WIDTH))
        self._w = np.empty((max(n_steps, 1), 4))
        self._cmd_k = np.empty(max(n_steps, 1), dtype=np.int64)
        self._n_steps = max(n_steps, 1)
        self.reference = _Rows(n_steps, reference_width)
        self.internals: _Rows | None = None
        self.labels: tuple[str, ...] = ()
        #: rows under other labels than the first sample's (a live switch to another law): labels -> rows
        self._other: dict[tuple[str, ...], _Rows] = {}

    def add_step(self, state: Sequence[float], w: Sequence[float], command_k: int) -> None:
        """The state before an integration [SI, see dynamics], the rotor speeds applied [rad/s] and
        the step index of the command they came from."""
        if self.n >= len(self._cmd_k):
            self._state = np.concatenate([self._state, np.empty_like(self._state)])
            self._w = np.concatenate([self._w, np.empty_like(self._w)])
            self._cmd_k = np.concatenate([self._cmd_k, np.empty_like(self._cmd_k)])
        i = self.n
        self._state[i] = state
        self._w[i] = w
        self._cmd_k[i] = command_k
        self.n = i + 1

    def add_reference(self, k: int, values: Sequence[float]) -> None:
        """``controller/reference`` values of step k."""
        self.reference.set(k, values)

    def add_internals(self, k: int, values: Sequence[float], labels: tuple[str, ...]) -> None:
        """``controller/internals`` values of step k, labelled ``labels`` (the law's declared signals;
        another law's after a live switch: each label set gets its own rows, joined in :meth:`arrays`)."""
        if self.internals is None:
            self.internals = _Rows(self._n_steps, len(values))
            self.labels = tuple(labels)
        if labels is self.labels or labels == self.labels:
            self.internals.set(k, values)
            return
        rows = self._other.get(labels)
        if rows is None:
            rows = self._other[labels] = _Rows(self._n_steps, len(labels))
        rows.set(k, values)

    def missing_internals(self) -> int | None:
        """Logged steps without controller signals (None if none ever came)."""
        if self.internals is None:
            return None
        seen = self.internals.seen[:self.n].copy()
        for rows in self._other.values():
            m = min(len(seen), len(rows.seen))
            seen[:m] |= rows.seen[:m]
        return int(self.n - seen.sum()) + max(0, self.n - len(seen))

    def _internals_rows(self, n: int) -> tuple[tuple[str, ...], np.ndarray]:
        """All labels (the first sample's, then new ones in order of appearance) and the first n rows
        under them (NaN where a step's law had no such signal)."""
        first = _rows_for(self.internals, n)
        if not self._other:
            return self.labels, first
        labels = union_labels([self.labels, *self._other])
        col = {lab: i for i, lab in enumerate(labels)}
        out = np.full((n, len(labels)), np.nan)
        out[:, :len(self.labels)] = first
        for labs, rows in self._other.items():
            r = _rows_for(rows, n)
            seen = np.zeros(n, dtype=bool)
            m = min(n, len(rows.seen))
            seen[:m] = rows.seen[:m]
            out[:, :len(self.labels)][seen] = np.nan     # that step's law was this one
            out[np.ix_(seen, [col[lab] for lab in labs])] = r[seen]
        return labels, out

    def arrays(self, h: float) -> dict[str, Any]:
        """The runner's time-series layout; h: step [s]."""
        n = self.n
        out: dict[str, Any] = {
            "t": np.arange(n, dtype=float) * h,
            "state": self._state[:n].copy(),
            "rotor_speeds": self._w[:n].copy(),
            "command_k": self._cmd_k[:n].copy(),
        }
        if self.reference.count:
            r = _rows_for(self.reference, n)
            a = 0
            for key in layout.REFERENCE_KEYS:
                b = a + layout.COLUMNS[key]
                out[key] = np.ascontiguousarray(r[:, a:b])
                a = b
        if self.internals is not None and (self.internals.count or self._other):
            for key, a in split_labelled(*self._internals_rows(n)).items():
                out[key] = np.ascontiguousarray(a)
        return out


def _rows_for(rows: _Rows, n: int) -> np.ndarray:
    """The first n rows (NaN where a step never came), as a contiguous copy."""
    v = rows.values[:n]
    if len(v) < n:
        v = np.concatenate([v, np.full((n - len(v), v.shape[1]), np.nan)])
    return np.ascontiguousarray(v)
