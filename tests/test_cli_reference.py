"""docs/CLI.md documents every command and option of the app (generated; regenerate when this fails)."""

from __future__ import annotations

from advgrasp_xsim.commands.reference import commands, options_of, reference_path, render, undocumented


def test_every_option_has_help_text():
    assert not undocumented(), f"give these a help text: {undocumented()}"


def test_the_reference_is_up_to_date():
    text = reference_path().read_text()
    assert text == render(), ("docs/CLI.md is out of date: run "
                              "`python -m advgrasp_xsim.commands.reference > docs/CLI.md`")
    for name, cmd in commands():
        assert f"## {name}" in text
        for p in options_of(cmd):
            assert f"`{p.opts[0]}`" in text, (name, p.opts[0])


def test_the_readme_links_the_reference():
    readme = (reference_path().parents[1] / "README.md").read_text()
    assert "docs/CLI.md" in readme
