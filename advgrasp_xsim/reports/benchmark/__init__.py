"""The cross-engine robustness report: the paper's tables per engine, a robustness card per adversarial object,
transfer and agreement, deformation, DNN vs physics; HTML and Markdown from the benchmark store's records.

Entry points: `build.write_report` (files) and `build.build_document` (content). Nothing is imported here so
the command line loads matplotlib only when a report is written.
"""
