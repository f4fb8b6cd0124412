"""The run-series layout: the arrays every run is logged as, in one place.

A *run series* is a dict of numpy arrays, one row per control sample k (t_k = k h), written
by the headless runner (:func:`sim_node.experiments.runner.simulate`, ``timeseries.npz``),
the compiled kernel (:mod:`sim_node.experiments.kernel`, the same arrays), the plant node's
sample log (``samples.npz``: the controller signals it received, NaN rows where none came)
and read back from a bag (:func:`sim_node.bag.reader.read_run`).  Metrics
(:func:`sim_node.experiments.runner.metrics_from_series`) and reports read it.

===============  ============  ===================================================================
key              shape         meaning [unit]
===============  ============  ===================================================================
``t``            (N,)          sample time t_k = k h [s]
``state``        (N, 12)       plant state x y z phi theta psi [m, rad], their rates [m/s, rad/s]
                               (doc/equations.md §1, Eq. 5)
``ref``          (N, 12)       trajectory reference x_r .. psi_r_dd (Eq. 41)
``x_d``          (N, 4)        X_d = (z_d, phi_d, theta_d, psi_d) [m, rad] (Eqs. 43-44)
``x_d_dot``      (N, 4)        its first derivative [m/s, rad/s]
``x_d_dd``       (N, 4)        its second derivative [m/s², rad/s²]
``e``            (N, 4)        tracking error X_d - X per control axis [m, rad]
``e_dot``        (N, 4)        its derivative [m/s, rad/s]
``u``            (N, 4)        U = (U_z [N], U_phi, U_theta, U_psi [N m]) after saturation
``u_raw``        (N, 4)        U before saturation (Eq. 26 acts on the difference)
``rotor_speeds`` (N, 4)        commanded rotor speeds w_1..w_4 [rad/s] (Eq. 40 inverted)
``dH``           (N, 4)        RBF network output dH (Eq. 12)
``eps``          (N, 4)        sliding variable eps (Eq. 18)
``eps_f``        (N, 4)        its filtered value (Eq. 28)
``rho``          (N, 4)        robust gain rho (Eqs. 19-20)
``W``            (N, 4, M)     RBF weights per axis, M centres (Eq. 27)
===============  ============  ===================================================================

The plant node's sample log adds ``command_k`` (N,) int64: the sample whose command was
applied over [t_k, t_k+1).
"""

from __future__ import annotations

from quad_rbf_ipid.messages import INTERNAL_GROUPS

#: the plant state's width (x, y, z, phi, theta, psi and their rates)
STATE_WIDTH = 12
#: per-sample columns of every key but ``t`` and ``W``, in the order runner and kernel log them
#: (``timeseries.npz`` keeps this order)
COLUMNS: dict[str, int] = {
    "state": STATE_WIDTH, "ref": 12, "x_d": 4, "x_d_dot": 4, "x_d_dd": 4, "e": 4, "e_dot": 4, "u": 4,
    "u_raw": 4, "rotor_speeds": 4, "dH": 4, "eps": 4, "eps_f": 4, "rho": 4,
}
#: the RBF weights: (N, 4, M)
WEIGHTS = "W"
#: every logged key after ``t``, in order (the runner's ``timeseries.npz``)
LOGGED: tuple[str, ...] = (*COLUMNS, WEIGHTS)
#: keys carried by ``controller/reference`` (split by :func:`quad_rbf_ipid.messages.split_reference`)
REFERENCE_KEYS: tuple[str, ...] = ("ref", "x_d", "x_d_dot", "x_d_dd")
#: keys carried by ``controller/internals`` besides W (:data:`quad_rbf_ipid.messages.INTERNAL_GROUPS`)
INTERNAL_KEYS: tuple[str, ...] = INTERNAL_GROUPS
#: the adaptation signals (the report's internals figure)
ADAPTATION_KEYS: tuple[str, ...] = ("dH", "eps", "eps_f", "rho")
#: what the metrics need: a series without these has no metrics
METRIC_KEYS: tuple[str, ...] = ("state", "ref", "x_d", "u")

assert set(REFERENCE_KEYS) | set(INTERNAL_KEYS) | {"state", "rotor_speeds"} == set(COLUMNS)
