"""Studies built on the core: the paper's two-link study, the mapping comparison and sweeps."""
