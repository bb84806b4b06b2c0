"""Reports built on the protocols: the cross-engine table (`crossengine`), the agreement helpers
(`agreement`) and the end-to-end demo (`demo`)."""
