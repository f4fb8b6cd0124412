"""``quadsil`` subcommands, one module each (see :mod:`sim_node.cli`)."""
