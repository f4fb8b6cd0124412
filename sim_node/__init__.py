"""sim_node: the software-in-the-loop rig for quad_rbf_ipid.

Plant model (Eq. 5, 40, 42), headless runner, ROS 2 plant node, SIL
orchestration, bag recording/replay/reporting and the ``quadsil`` CLI.
Depends on ``quad_rbf_ipid``; the controller side never imports this package.
"""
