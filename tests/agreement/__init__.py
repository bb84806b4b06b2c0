"""Property-based agreement between the analytic metrics and simulated slip (issue 6, docs/AGREEMENT.md)."""
