"""sim_node: the software-in-the-loop rig for quad_rbf_ipid, in rooms that import only downwards.

* :mod:`sim_node.plant` -- the plant model (Eq. 5, 40, 42; RK4), pure Python;
* :mod:`sim_node.experiments` -- headless runs (runner, compiled kernel) and studies (tuning,
  sweeps, parallel backends), pure Python;
* :mod:`sim_node.bag` -- recording, reading, recovering, reporting and replaying bags;
* :mod:`sim_node.rig` -- the ROS 2 processes (plant node, fault relay) and SIL orchestration;
* :mod:`sim_node.commands` and :mod:`sim_node.cli` -- the ``quadsil`` command line.

Depends on ``quad_rbf_ipid``; the controller side never imports this package.
"""
