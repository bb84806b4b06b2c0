"""Property-based agreement between the analytic metrics and simulated slip (docs/AGREEMENT.md)."""
