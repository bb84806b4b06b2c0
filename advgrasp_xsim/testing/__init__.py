"""Property-based regression tests for grasps: the agreement properties as a public API (docs/TESTING.md).

- `cases`: the hashable cases (`Case` for generated built-in solids, `MeshCase` for a user's object and grasp).
- `checks`: each property as a plain function of (engine, case) returning a readable `Record`.
- `crossengine`: the cross-engine property and the documented deviations that explain a disagreement.
- `strategies`: hypothesis strategies (needs the `[test]` extra; nothing else here imports hypothesis).
- `run`, `baseline`: what the `advgrasp-xsim check` command runs, and its regression baselines.
- `plugin`: the pytest plugin (`xsim_engine` fixture, `--xsim-engines`, the `xsim_slow` marker).

Importing this package imports nothing heavy; import the submodule you need.
"""
