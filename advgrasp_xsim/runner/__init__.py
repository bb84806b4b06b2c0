"""The benchmark runner: jobs, the SQLite results store and the executors (local pool, Ray)."""
