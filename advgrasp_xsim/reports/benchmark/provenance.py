"""Where the numbers come from: engine versions, settings hashes, suite file, package version.

Said once, in the report's appendix (the tables carry their units only).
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


def provenance_items(idx: BenchmarkIndex, store: str) -> list[str]:
    """The appendix's lines, said once for the whole report: store (as the caller names it, relative to the
    report), suite file, package versions, engines with versions and settings hashes, attack settings."""
    vers = engine_versions(idx)
    hashes = settings_hashes(idx)
    d = idx.data
    return [f"store: {store}",
            f"suite file: {d.suite_file or 'unknown'}" + (f" (sha256 {d.suite_sha256})" if d.suite_sha256 else ""),
            f"advgrasp-xsim: {', '.join(package_versions(idx)) or 'unknown'}",
            "engines: " + ("; ".join(f"{e} {'/'.join(vers.get(e, [])) or 'version unknown'}, settings "
                                      f"{', '.join(hashes.get(e, [])) or '—'}" for e in idx.engines) or "none"),
            "attack settings: " + (", ".join(hashes.get("attack", [])) or "—")]
