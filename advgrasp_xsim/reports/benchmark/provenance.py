"""Where the numbers come from: engine versions, settings hashes, suite file, package version.

Attached to every table so a table copied out of the report still says what produced it.
"""

from __future__ import annotations

from collections import defaultdict

from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex


def engine_versions(idx: BenchmarkIndex) -> dict[str, list[str]]:
    out: dict[str, set[str]] = defaultdict(set)
    for m in idx.data.measurements:
        if m.engine_version:
            v = m.engine_version
            out[m.engine].add(v[len(m.engine):].strip() if v.lower().startswith(m.engine.lower()) else v)
    return {e: sorted(out.get(e, set())) for e in idx.engines}


def settings_hashes(idx: BenchmarkIndex) -> dict[str, list[str]]:
    """engine -> measurement settings hashes; 'attack' -> attack settings hashes (first 12 hex digits)."""
    out: dict[str, set[str]] = defaultdict(set)
    for m in idx.data.measurements:
        out[m.engine].add(m.settings_hash[:12])
    for a in idx.data.attacks:
        out["attack"].add(a.settings_hash[:12])
    return {k: sorted(v) for k, v in out.items()}


def package_versions(idx: BenchmarkIndex) -> list[str]:
    vs = {idx.data.package_version} | {r.package_version for r in idx.data.measurements} \
        | {r.package_version for r in idx.data.attacks}
    return sorted(v for v in vs if v)


def provenance_note(idx: BenchmarkIndex, units: str) -> str:
    """One line: units; engines with versions and settings hashes; suite file; package version."""
    vers = engine_versions(idx)
    hashes = settings_hashes(idx)
    engines = "; ".join(f"{e} {'/'.join(vers[e]) or 'version unknown'} (settings {', '.join(hashes.get(e, [])) or '—'})"
                        for e in idx.engines) or "no engine"
    attack = ", ".join(hashes.get("attack", [])) or "—"
    suite = idx.data.suite_file or "unknown suite file"
    if idx.data.suite_sha256:
        suite += f" (sha256 {idx.data.suite_sha256[:12]})"
    pkg = ", ".join(package_versions(idx)) or "unknown"
    return (f"Units: {units}. Engines: {engines}. Attack settings {attack}. Suite: {suite}. "
            f"advgrasp-xsim {pkg}.")
