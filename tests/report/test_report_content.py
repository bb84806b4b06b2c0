"""The report built from the hand-made fixture store: every section, and exactly the fixture's numbers.

The expected values are worked out by hand from tests/report/fixture_store.py (MinGF in N):
- PyBullet, box_a two-finger MinGF: origin (10.0 + 12.0) / 2 = 11.00, ALC (14.0 + 12.2) / 2 = 13.10, AdvGrasp
  (16.0 + 11.0) / 2 = 13.50 (the strongest, bold); AGS failed everywhere: no value.
- Median over engines: origin per grasp 10.2 and 12.0 -> 11.10; ALC 14.0 and 12.4 -> 13.20; AdvGrasp 16.0 and
  median(11.0, 11.0) = 11.0 (SAPIEN invalid) -> 13.50.
- SAPIEN AdvGrasp two-finger MinGF: only dexnet #1 is valid -> 16.00 (1).
- ALC MinGF verdicts (pybullet, mujoco, sapien): dexnet #1 S S N, dexnet #2 N S N, gendex #1 S S S: PyBullet
  2/3, SAPIEN 1/3, all agree 1/3, kappa 0; AdvGrasp: S S S, E E I, N N N: kappa 40/58 = 0.69.
"""

from __future__ import annotations

import csv
import json
import re
from html import unescape
from pathlib import Path

import pytest

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.reports.benchmark.build import build_document, write_report
from advgrasp_xsim.reports.benchmark.answers import (Q_AGREEMENT, Q_DNN, Q_PAPER, Q_SUCCESS, Q_SURVIVAL,
                                                     survival_thresholds)
from advgrasp_xsim.reports.benchmark.document import Answer, Details, Document, Figure, Table
from advgrasp_xsim.reports.benchmark.outcomes import outcomes
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex
from advgrasp_xsim.reports.benchmark.tables import find_paper_tables
from advgrasp_xsim.reports.benchmark.transfer import transfer_stats
from advgrasp_xsim.runner.records import BenchmarkData

from .fixture_store import fixture_data, origin_sha

#: Made-up reference values in the paper file's schema (the real file is read from ../shared, never copied).
PAPER_TABLES = {
    "source": "AdvGrasp (IJCAI 2025), test values", "units": {"mingf_n": "N", "maxlm_kg": "kg", "maxed_n": "N"},
    "methods": ["origin", "alc", "ags", "advgrasp"],
    "table1": {"box_a": {"two_finger": {"mingf_n": {"origin": 11.0, "alc": 21.5, "ags": 18.0, "advgrasp": 20.0},
                                        "maxlm_kg": {"origin": 3.1, "alc": 2.9, "ags": 2.8, "advgrasp": 2.7}},
                         "three_finger": {"mingf_n": {"origin": 7.0, "alc": 9.0, "ags": 8.0, "advgrasp": 9.5},
                                          "maxlm_kg": {"origin": 4.0, "alc": 1.5, "ags": 2.0, "advgrasp": 3.0}}},
               "other_object": {"two_finger": {"mingf_n": {"origin": 1.0, "alc": 2.0, "ags": 3.0, "advgrasp": 4.0}}}},
    "table2": {"box_a": {"two_finger": {"maxed_n": {"origin": 20.0, "alc": 18.0, "ags": 19.0, "advgrasp": 17.0}}}},
}


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("paper") / "advgrasp_tables.json"
    p.write_text(json.dumps(PAPER_TABLES))
    return p


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory, paper_file: Path) -> tuple[Path, Document]:
    data, meshes = fixture_data()
    out = tmp_path_factory.mktemp("report") / "out"
    write_report(data, out, meshes.get, title="Fixture report", paper_tables=paper_file,
                 origin_shas={"box_a": origin_sha()})
    doc = build_document(data, meshes.get, tmp_path_factory.mktemp("figs"), "Fixture report",
                         origin_shas={"box_a": origin_sha()})
    return out, doc


def _table(doc: Document, name: str) -> Table:
    found = [t for t in doc.tables() if t.name == name]
    assert found, f"no table {name}; have {[t.name for t in doc.tables()]}"
    return found[0]


def _row(t: Table, first: str) -> list[str]:
    rows = [[c.text for c in r] for r in t.rows if r[0].text == first]
    assert rows, f"{t.name}: no row {first}"
    return rows[0]


def _bold(t: Table, first: str) -> list[str]:
    row = next(r for r in t.rows if r[0].text == first)
    return [t.header[i] + ":" + c.text for i, c in enumerate(row) if c.bold]


def test_table1_per_engine_and_median(report: tuple[Path, Document]) -> None:
    _, doc = report
    pb = _table(doc, "table1_pybullet")
    assert pb.header[:5] == ["object", "Origin", "ALC", "AGS", "AdvGrasp"]
    assert _row(pb, "box_a")[1:5] == ["11.00 (2)", "13.10 (2)", "—", "13.50 (2)"]
    assert _row(pb, "box_a")[5:9] == ["3.00 (2)", "2.50 (2)", "—", "2.50 (2)"]  # two-finger MaxLM (kg)
    assert _row(pb, "box_a")[9:13] == ["6.00 (1)", "8.00 (1)", "—", "6.20 (1)"]  # three-finger MinGF
    # the strongest attack of each group is bold; MaxLM ties (2.50, 2.50) are both bold
    assert _bold(pb, "box_a")[:3] == ["AdvGrasp:13.50 (2)", "ALC:2.50 (2)", "AdvGrasp:2.50 (2)"]
    assert "ALC:8.00 (1)" in _bold(pb, "box_a")
    assert _row(_table(doc, "table1_median"), "box_a")[1:5] == ["11.10 (2)", "13.20 (2)", "—", "13.50 (2)"]
    assert _row(_table(doc, "table1_sapien"), "box_a")[4] == "16.00 (1)"
    assert pb.group_header is not None and pb.group_header[1] == ("two-finger MinGF (N)", 4)


def test_table2_bound_and_units(report: tuple[Path, Document]) -> None:
    _, doc = report
    t = _table(doc, "table2_pybullet")
    # three-finger MaxED: ALC known only as a bound (> 40 N), marked *; the strongest (smallest) is AdvGrasp
    assert _row(t, "box_a")[5:9] == ["20.0 (1)", "40.0* (1)", "—", "20.5 (1)"]
    assert "AdvGrasp:20.5 (1)" in _bold(t, "box_a")
    # the tables carry their units; the provenance is said once, in the appendix
    for name in ("table1_pybullet", "table2_median", "agreement", "success_mingf", "deformation", "dnn_confusion"):
        note = _table(doc, name).note
        assert ("Units:" in note or "Counts of" in note) and "py5e77000000" not in note and "3.2.6" not in note
    appendix = next(s for s in doc.sections if s.anchor == "appendix")
    prov = " ".join(" ".join(b.items) for b in appendix.blocks if hasattr(b, "items"))
    assert "pybullet 3.2.6" in prov and "py5e77000000" in prov and "suites/advgrasp20.json" in prov
    assert "advgrasp-xsim: 0.1.0" in prov


def test_narrow_tables_rows_are_engines_and_methods(report: tuple[Path, Document]) -> None:
    out, doc = report
    t = _table(doc, "table1_mingf_two_finger")
    assert t.header == ["object", "variant", "pybullet", "mujoco", "sapien", "engines' median"]
    rows = {r[1].text: [c.text for c in r] for r in t.rows}
    assert rows["ALC"][2:] == ["13.10 (2)", "15.10 (2)", "11.40 (2)", "13.20 (2)"]
    assert rows["AdvGrasp"][4] == "16.00 (1)"  # SAPIEN: dexnet #2 invalid
    assert "AGS" not in rows  # no value anywhere: no row
    # the 17-column layout is CSV only
    assert _table(doc, "table1_pybullet").hidden and (out / "tables" / "table1_pybullet.csv").is_file()
    assert len(_table(doc, "table1_pybullet").header) == 17 and not _table(doc, "table1_mingf_two_finger").csv
    with_paper = [t for t in (out / "REPORT.md").read_text().split("**") if t.startswith("Table 1 (counteracting "
                                                                                         "gravity): two-finger MinGF")]
    assert with_paper
    md = (out / "REPORT.md").read_text()
    assert "| object | variant | pybullet | mujoco | sapien | engines' median | paper |" in md
    assert "| box_a | ALC | 13.10 (2) | **15.10 (2)** | 11.40 (2) | 13.20 (2) | **21.5** |" in md


def test_paper_reference_tables(report: tuple[Path, Document]) -> None:
    out, _ = report
    md = (out / "REPORT.md").read_text()
    assert "AdvGrasp (IJCAI 2025)" in md
    assert "| object | variant | pybullet | mujoco | sapien | engines' median | paper |" in md
    rows = list(csv.DictReader(open(out / "tables" / "table1_paper.csv")))
    got = {(r["gripper"], r["metric"], r["variant"]): float(r["mean"]) for r in rows}
    assert got[("two_finger", "mingf", "alc")] == 21.5 and got[("three_finger", "maxlm", "alc")] == 1.5
    assert {r["object"] for r in rows} == {"box_a"}  # only the store's objects
    strongest = {(r["gripper"], r["metric"]): r["variant"] for r in rows if r["strongest"] == "True"}
    assert strongest == {("two_finger", "mingf"): "alc", ("two_finger", "maxlm"): "advgrasp",
                         ("three_finger", "mingf"): "advgrasp", ("three_finger", "maxlm"): "alc"}
    t2 = list(csv.DictReader(open(out / "tables" / "table2_paper.csv")))
    assert {r["variant"]: float(r["mean"]) for r in t2} == {"origin": 20.0, "alc": 18.0, "ags": 19.0,
                                                           "advgrasp": 17.0}


def test_agreement_fractions_and_kappa(report: tuple[Path, Document]) -> None:
    _, doc = report
    t = _table(doc, "agreement")
    rows = {(r[0].text, r[1].text): [c.text for c in r] for r in t.rows}
    h = t.header
    alc = rows[("alc", "MinGF")]
    assert alc[h.index("succeeded in pybullet")] == "2/3 (67 %)"
    assert alc[h.index("succeeded in mujoco")] == "3/3 (100 %)"
    assert alc[h.index("succeeded in sapien")] == "1/3 (33 %)"
    assert alc[h.index("analytic predicts success")] == "3/3 (100 %)"
    assert alc[h.index("all engines agree")] == "1/3 (33 %)"
    assert alc[h.index("Fleiss' kappa")] == "0.00"
    assert alc[h.index("analytic = pybullet")] == "2/3 (67 %)"
    adv = rows[("advgrasp", "MinGF")]
    assert adv[h.index("Fleiss' kappa")] == "0.69"
    assert adv[h.index("succeeded in sapien")] == "1/2 (50 %)"  # the invalid one is not judged
    assert adv[h.index("all engines agree")] == "2/3 (67 %)"
    assert rows[("alc", "MaxLM")][h.index("Fleiss' kappa")] == "—"  # every verdict the same: undefined
    assert ("ags", "MinGF") not in rows  # no finished AGS attack: no row, and the store summary says so


def test_disagreements_labelled_with_deviations(report: tuple[Path, Document]) -> None:
    _, doc = report
    ex = _table(doc, "disagreements_explained")
    un = _table(doc, "disagreements_unexplained")

    def find(t: Table, grasp: str, method: str, metric: str, kind: str) -> list[str] | None:
        for r in t.rows:
            cells = [c.text for c in r]
            if cells[:4] == [grasp, method, metric, kind]:
                return cells
        return None

    # dexnet #2 ALC: only MuJoCo sees the attack, with a MinGF 3.7 N above the others: its coupled cone
    row = find(ex, "box_a dexnet #2", "alc", "MinGF", "engines")
    assert row is not None and row[-1] == "mujoco-coupled-cone"
    # dexnet #1 ALC: SAPIEN sees no effect, lower than the others: no documented deviation makes SAPIEN lower
    assert find(un, "box_a dexnet #1", "alc", "MinGF", "engines") is not None
    # the analytic drop predicted success, SAPIEN shows none: the convex pieces fill the dents
    row = find(ex, "box_a dexnet #1", "alc", "MinGF", "analytic vs sapien")
    assert row is not None and row[-1] == "convex-hull-fill"
    assert find(un, "box_a gendex #1", "alc", "MaxED", "engines") is not None


def test_cards_verdicts_deformation_and_pictures(report: tuple[Path, Document]) -> None:
    out, doc = report
    cards = next(s for s in doc.sections if s.anchor == "cards")
    details = {b.title: b for b in cards.blocks if isinstance(b, Details)}
    assert set(details) == {f"box_a {g}, {m}" for g in ("dexnet #1", "dexnet #2", "gendex #1")
                            for m in ("alc", "ags", "advgrasp")}
    card = details["box_a dexnet #1, alc"]
    table = next(b for b in card.blocks if isinstance(b, Table))
    rows = {(r[0].text, r[1].text): [c.text for c in r] for r in table.rows}
    assert rows[("MinGF (N)", "pybullet")][2:] == ["10.00", "14.00", "+4.00", "±0.40", "attack succeeded"]
    assert rows[("MinGF (N)", "sapien")][2:] == ["10.20", "10.40", "+0.20", "±0.40", "no effect"]
    assert rows[("MaxLM (kg)", "mujoco")][4:] == ["-0.50", "±0.20", "attack succeeded"]
    assert rows[("MaxED (N)", "pybullet")][5:] == ["±2.00", "no effect"]
    assert rows[("MinGF (N)", "analytic")][2:5] == ["10.00", "14.00", "+4.00"]
    text = " ".join(getattr(b, "text", "") for b in card.blocks)
    assert "LC 0.8500 → 0.6000" in text and "GS 0.3000 → 0.2000" in text and "Hausdorff 1.00 mm" in text
    assert any(isinstance(b, Figure) for b in card.blocks)
    adv2 = details["box_a dexnet #2, advgrasp"]
    rows = {(r[0].text, r[1].text): [c.text for c in r] for r in
            next(b for b in adv2.blocks if isinstance(b, Table)).rows}
    assert rows[("MinGF (N)", "pybullet")][-1] == "made the grasp easier"
    assert rows[("MinGF (N)", "sapien")][3:] == ["invalid", "—", "±0.40", "invalid"]
    failed = details["box_a dexnet #1, ags"]
    assert "Attack failed: worker crashed (signal 11)." in failed.blocks[0].text  # type: ignore[union-attr]
    pngs = sorted(p.name for p in (out / "figures").glob("shape_*.png"))
    assert len(pngs) == 6 and all((out / "figures" / p.replace(".png", ".svg")).is_file() for p in pngs)


def test_deformation_and_dnn(report: tuple[Path, Document]) -> None:
    _, doc = report
    d = _table(doc, "attacks")
    row = next([c.text for c in r] for r in d.rows if r[0].text == "box_a dexnet #2" and r[1].text == "advgrasp")
    assert row[4] == "2.00" and row[6:] == ["352", "25.0", "30.0", "24.0"]  # Hausdorff mm; evaluations; s
    p = _table(doc, "dnn_proportions")
    # per engine and grasp group: the originals all good and held (kappa undefined: one answer only); on ALC
    # the classifier says good for dexnet #1 only, physics holds dexnet #2 only: kappa (1/3 - 5/9) / (4/9) = -0.5
    assert [c.text for c in p.rows[0]] == ["pointnetgpd", "pybullet", "original", "3/3 (100 %, CI 44-100 %)",
                                           "3/3 (100 %, CI 44-100 %)", "—"]
    assert [c.text for c in p.rows[1]] == ["pointnetgpd", "pybullet", "alc", "1/3 (33 %, CI 6-79 %)",
                                           "1/3 (33 %, CI 6-79 %)", "-0.50"]
    assert len(p.rows) == 2  # advgrasp has no classifier record
    c = _table(doc, "dnn_confusion")
    assert [x.text for x in c.rows[1]] == ["pointnetgpd", "pybullet", "alc", "0", "1", "1", "1"]
    assert "hold-force rule of these records: 50" in c.note  # records without a rule were measured at 50 N
    out, _ = report
    assert (out / "figures" / "dnn_vs_physics.png").is_file()  # the method's proportions figure


def test_dnn_names_the_hold_force_rule(tmp_path: Path) -> None:
    data, _ = fixture_data()
    ruled = [m.model_copy(update={"hold_force": "origin:1.25"}) if m.metric == "hold" else m
             for m in data.measurements]
    doc = build_document(data.model_copy(update={"measurements": ruled}), lambda sha: None, tmp_path)
    assert "hold-force rule of these records: origin:1.25" in _table(doc, "dnn_confusion").note
    answer = next(b for b in doc.intro if isinstance(b, Answer) and b.question == Q_DNN)
    assert answer.answer.startswith("With the hold grip 1.25 x the original's MinGF: pybullet: physics held 100 % "
                                    "of the originals and 33 % of the adversarial grasps")


def test_first_screen_answers_with_intervals(report: tuple[Path, Document]) -> None:
    """The answers are read from the same numbers as the tables: ALC's MinGF changes in PyBullet are +4.0, +0.2
    and +2.0 N (mean 2.07, every resample's mean above 0); SAPIEN's +0.2, +0.0 and +2.0 N include ~0."""
    out, doc = report
    answers = [b for b in doc.intro if isinstance(b, Answer)]
    assert [a.question for a in answers] == [Q_SUCCESS, Q_SURVIVAL, Q_AGREEMENT, Q_DNN, Q_PAPER]
    assert answers[0].headline and answers[0].figure is not None
    first = answers[0].answer
    assert "alc raised MinGF in pybullet (+2.07 N [" in first and "not resolved with 3 grasps" in first
    assert "sapien" not in first.split("not resolved")[0].split("alc raised MinGF in mujoco")[0]
    t = _table(doc, "success_mingf")
    rows = {(r[0].text, r[1].text): [c.text for c in r] for r in t.rows}
    assert rows[("alc", "pybullet")][2] == "2/3 (67 %, CI 21-94 %)"
    assert rows[("alc", "pybullet")][4] == "raised MinGF in pybullet"
    assert rows[("alc", "sapien")][4] == "not resolved in sapien with 3 grasps"
    assert rows[("alc", "sapien")][3].startswith("+0.67 N [-0.20, +2.00]")
    assert rows[("advgrasp", "sapien")][3].endswith("(n 2)")  # the invalid one is not a grasp of the mean
    assert answers[1].answer.startswith("Median MinGF in N (origin / alc / advgrasp): pybullet 10.0 / 12.2 / 11.0")
    assert answers[2].answer.startswith("Fleiss' kappa of the attack verdicts over pybullet, mujoco, sapien: "
                                        "MinGF 0.47 (6 attacks)")
    assert "MaxLM undefined" in answers[2].answer
    assert answers[4].figure is None and answers[4].answer.startswith("Not answered: the paper's published values")
    # with the (made-up) paper values: ALC raises MinGF most there, AdvGrasp in the engines' median here
    md = (out / "REPORT.md").read_text()
    assert ("The strongest attack on two-finger grasps (mean over the shared objects; here the engines' median): "
            "MinGF alc in the paper, advgrasp here;") in md and "figures/reproduction.png" in md
    # each answer's figure text is at least 10 px even when the page shows it at 75 %
    figs = [b.figure for b in doc.intro if isinstance(b, Answer) and b.figure is not None]
    assert len(figs) == 4 and all(f.min_text_px is not None and 0.75 * f.min_text_px >= 10.0 for f in figs)


def test_survival_thresholds_and_pairwise_kappa(report: tuple[Path, Document]) -> None:
    _, doc = report
    data, _ = fixture_data()
    idx = BenchmarkIndex.build(data)
    th = survival_thresholds(idx)
    assert sorted(th[("pybullet", "origin")]) == [6.0, 10.0, 12.0]
    assert sorted(th[("sapien", "advgrasp")]) == [6.3, 16.0]  # the invalid measurement is no grasp of the curve
    ts = transfer_stats(idx, outcomes(idx))
    # ALC MinGF verdicts (S S N, N S N, S S S): pybullet-mujoco agree on 2 of 3 -> kappa 0 (mujoco one answer)
    g = ts.group("alc", "mingf")
    assert g is not None and g.cohen[("pybullet", "mujoco")] == (None, 3) or g.cohen[("pybullet", "mujoco")][0] == 0
    # pybullet vs sapien: S/N, N/N, S/S -> p_o 2/3, p_e 2/3 * 1/3 + 1/3 * 2/3 = 4/9 -> kappa 0.4
    assert g.cohen[("pybullet", "sapien")][0] == pytest.approx(0.4) and g.cohen[("pybullet", "sapien")][1] == 3
    causes = _table(doc, "disagreement_causes")
    counts = {(r[0].text, r[1].text): int(r[2].text) for r in causes.rows}
    assert sum(counts.values()) == len(ts.disagreements)
    assert counts[("convex-hull-fill", "analytic vs engine")] >= 1
    assert causes.rows[-1][0].text == "unexplained"


def test_outputs_self_contained_and_complete(report: tuple[Path, Document]) -> None:
    out, doc = report
    html = (out / "index.html").read_text()
    md = (out / "REPORT.md").read_text()
    titles = ("The paper's tables, per engine", "Transfer and agreement", "DNN vs physics",
              "Deformation and attack cost", "Robustness cards", "Appendix: provenance and store status")
    for title in titles:
        assert title in unescape(html) and f"## {title}" in md
    # the same order in both: the answers, then the sections
    assert [md.index(f"## {t}") for t in titles] == sorted(md.index(f"## {t}") for t in titles)
    assert md.index("### " + Q_SUCCESS) < md.index("### " + Q_PAPER) < md.index("## " + titles[0])
    assert unescape(html).index(Q_SUCCESS) < unescape(html).index(titles[0])
    # the store's path relative to the report, never absolute; the provenance once
    assert "/tmp/fixture" not in md and "/tmp/fixture" not in html
    import os
    assert f"store: {os.path.relpath('/tmp/fixture/RUN.sqlite', out.resolve())}" in md
    assert md.count("py5e77000000") == 1
    assert "<script" not in html and "<link" not in html and "http://" not in html and "https://" not in html
    srcs = re.findall(r'src="([^"]*)"', html)
    assert len(srcs) == 12 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "unfinished jobs: 4 pending" in md and "method ags has no finished attack" in md
    assert "- attack ags failed: worker crashed (signal 11) (x3)" in md
    assert "- mingf invalid (sapien): object left the gripper's workspace (x1)" in md
    assert '<details><summary>Every disagreement (' in html and "disagreements_unexplained.csv" in md
    shown = [t for t in doc.tables() if t.csv]
    # (the written report also has the paper's two reference tables; `doc` was built without them)
    assert sorted(p.stem for p in (out / "tables").glob("*.csv")) == sorted(
        [t.name for t in shown] + ["table1_paper", "table2_paper"])
    with open(out / "tables" / "table1_median.csv") as f:
        med = {(r["gripper"], r["metric"], r["variant"]): r for r in csv.DictReader(f)}
    assert float(med[("two_finger", "mingf", "alc")]["mean"]) == pytest.approx(13.2)
    assert med[("two_finger", "mingf", "alc")]["n"] == "2"
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".out")]  # no temporary folder left


def test_partial_and_empty_stores(tmp_path: Path, paper_file: Path) -> None:
    data, meshes = fixture_data()
    only = [m for m in data.measurements if m.variant == "origin" and m.engine == "pybullet" and m.metric != "hold"]
    partial = data.model_copy(update={"measurements": only, "attacks": data.attacks[:1], "classifications": []})
    out = tmp_path / "partial"
    write_report(partial, out, lambda sha: None, paper_tables=paper_file)
    md = (out / "REPORT.md").read_text()
    assert "engine mujoco was asked for but has no finished measurement" in md
    assert "method advgrasp has no finished attack" in md
    assert "1 card(s) have no picture" in md
    assert "## DNN vs physics" not in md  # neither classifier nor hold records
    assert "Not answered: the store has no classifier records" in md
    assert "Not answered yet: no attack has both its original and its adversarial measurement" in md
    assert "No attack has both its original and its adversarial measurement in one engine yet" in md
    assert "Transfer and agreement per method and metric" not in md  # no empty table
    empty = tmp_path / "empty"
    write_report(BenchmarkData(store="x.sqlite"), empty, lambda sha: None, paper_tables=paper_file)
    md = (empty / "REPORT.md").read_text()
    assert "No adversarial object in the store yet." in md and "No finished attack in the store yet." in md
    assert "no measurement of MinGF or MaxLM in the store" in md


def test_physics_side_without_classifier(tmp_path: Path) -> None:
    data, _ = fixture_data()
    doc = build_document(data.model_copy(update={"classifications": []}), lambda sha: None, tmp_path)
    t = _table(doc, "physics_hold")
    # PyBullet hold trials: the three originals held; on ALC only dexnet #2 held
    assert [[c.text for c in r] for r in t.rows] == [["original", "3/3 (100 %)"], ["adversarial", "1/3 (33 %)"]]


def test_atomic_replace_and_failure_keeps_old(tmp_path: Path) -> None:
    data, meshes = fixture_data()
    out = tmp_path / "rep"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    small = data.model_copy(update={"attacks": [], "classifications": []})
    write_report(small, out, meshes.get)
    assert not (out / "stale.txt").exists() and (out / "index.html").is_file()
    before = (out / "index.html").read_text()

    def broken(sha: str) -> None:
        raise RuntimeError("disk gone")

    with pytest.raises(RuntimeError):
        write_report(data, out, broken, origin_shas={"box_a": origin_sha()})
    assert (out / "index.html").read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


def test_paper_tables_option_and_default(tmp_path: Path, paper_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data, _ = fixture_data()
    with pytest.raises(UserError, match="--paper-tables .* is not a file"):
        write_report(data, tmp_path / "rep", lambda sha: None, paper_tables=tmp_path / "none.json")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setenv("ADVGRASP_PAPER_TABLES", str(paper_file))
    assert find_paper_tables(None) == paper_file
    monkeypatch.setenv("ADVGRASP_PAPER_TABLES", str(tmp_path / "absent.json"))
    write_report(data, tmp_path / "rep", lambda sha: None)
    md = (tmp_path / "rep" / "REPORT.md").read_text()
    assert "The paper's published values are absent" in md and "absent.json not found" in md


@pytest.mark.parametrize("keep", [2, 3, 5, 7])
def test_any_partial_store_gives_a_report_without_empty_tables(tmp_path: Path, keep: int) -> None:
    """Every keep-th record only (as a run still going might hold): the report builds, no shown table is empty."""
    data, _ = fixture_data()
    part = data.model_copy(update={"attacks": data.attacks[::keep], "measurements": data.measurements[::keep],
                                   "classifications": data.classifications[::keep]})
    doc = build_document(part, lambda sha: None, tmp_path)
    empty = [t.name for t in doc.tables() if not t.hidden and not t.rows]
    assert empty == []
    assert len(doc.sections) >= 4


def test_measurements_with_another_hand_are_left_out_and_said(tmp_path: Path) -> None:
    """A store holding parametric and robotiq rows: the default report is exactly the parametric one (the same
    Table 1 as the fixture alone) and says how many robotiq rows it left out; --gripper-model robotiq shows them."""
    data, meshes = fixture_data()
    robotiq = [m.model_copy(update={"gripper_model": "robotiq", "key": m.key + "-r",
                                    "value": None if m.value is None else m.value + 100.0})
               for m in data.measurements]
    both = data.model_copy(update={"measurements": data.measurements + robotiq})
    plain = build_document(data, meshes.get, tmp_path / "a", "r", origin_shas={"box_a": origin_sha()})
    mixed = build_document(both, meshes.get, tmp_path / "b", "r", origin_shas={"box_a": origin_sha()})
    name = _table(plain, "table1_pybullet").name
    assert _table(mixed, name).rows == _table(plain, name).rows
    from advgrasp_xsim.reports.benchmark.markdown import render_markdown

    text = render_markdown(mixed)
    assert f"{len(robotiq)} measurements with the robotiq hand are in the store and not in this report" in text
    only = build_document(both, meshes.get, tmp_path / "c", "r", origin_shas={"box_a": origin_sha()},
                          gripper_model="robotiq")
    shifted = _row(_table(only, name), _table(plain, name).rows[0][0].text)
    assert shifted != _row(_table(plain, name), _table(plain, name).rows[0][0].text)


def test_pose_samples_enter_as_the_per_grasp_median(tmp_path: Path) -> None:
    """PyBullet's origin MinGF of dexnet #1 is 10.0 N; two perturbed poses measure 12.0 and 13.0 N, so the report
    uses their median with the nominal, 12.0 N: Table 1's two-finger origin cell becomes (12.0 + 12.0) / 2."""
    data, _ = fixture_data()
    nominal = next(m for m in data.measurements if (m.grasp.family, m.grasp.rank, m.variant, m.engine, m.metric)
                   == ("dexnet", 1, "origin", "pybullet", "mingf"))
    samples = [nominal.model_copy(update={"key": f"{nominal.key}-{i}", "pose_sample": i, "value": v,
                                          "bound_value": v}) for i, v in ((1, 12.0), (2, 13.0))]
    doc = build_document(data.model_copy(update={"measurements": data.measurements + samples}), lambda sha: None,
                         tmp_path)
    assert _row(_table(doc, "table1_pybullet"), "box_a")[1] == "12.00 (2)"
    poses = _table(doc, "poses")
    assert [c.text for c in poses.rows[0]] == ["pybullet", "MinGF", "1", "1.50", "1/1", "3"]
    assert poses.csv_rows == [["box_a dexnet #1", "origin", "pybullet", "mingf", "N", 10.0, 11.0, 12.0, 12.5, 3]]
    assert "per-grasp medians over up to 3 grasp poses" in doc.intro[0].text  # type: ignore[union-attr]
