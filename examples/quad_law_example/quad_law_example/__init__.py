"""An example law for quad_rbf_ipid: registered as ``pd_hover`` through the entry point group
``quad_rbf_ipid.laws`` (see pyproject.toml and quad_rbf_ipid's doc/laws.md)."""
