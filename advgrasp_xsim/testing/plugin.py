"""pytest plugin for property tests of your grasps (entry point `pytest11`, active once advgrasp-xsim is installed;
or `-p advgrasp_xsim.testing.plugin`). docs/TESTING.md shows a ten-line test file.

- `xsim_engine`: a fixture parametrised over the installed engines (session-scoped, so hypothesis' `@given`
  accepts it); with none installed the tests are skipped, saying what to install.
- `--xsim-engines pybullet,sapien`: run in these engines only (each must be installed: a usage error otherwise).
- `@pytest.mark.xsim_slow`: marks engine tests that take long; deselect them with `-m "not xsim_slow"`.

The names are prefixed `xsim` so that they clash with no project's own fixtures or options.
"""

from __future__ import annotations

import pytest

OPTION = "--xsim-engines"
MARKER = "xsim_slow"


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("advgrasp-xsim", "advgrasp-xsim grasp property tests")
    group.addoption(OPTION, action="store", default=None, metavar="ENGINES",
                    help="comma-separated physics engines for the xsim_engine fixture (default: every installed)")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", f"{MARKER}: a slow physics-engine test (advgrasp-xsim); deselect with "
                                       f"-m 'not {MARKER}'")
    if config.getoption(OPTION) is not None:
        selected_engines(config)  # a wrong engine name is a usage error before collection


def selected_engines(config: pytest.Config) -> list[str]:
    """The engines of --xsim-engines (checked), else every installed one (possibly none)."""
    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.testing.engines import installed_engines, parse_engines

    text = config.getoption(OPTION)
    if text is None:
        return installed_engines()
    try:
        return parse_engines(text)
    except UserError as err:
        raise pytest.UsageError(f"{OPTION}: {err}") from None


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "xsim_engine" not in metafunc.fixturenames:
        return
    engines = selected_engines(metafunc.config)
    if engines:
        metafunc.parametrize("xsim_engine", engines, ids=engines, indirect=True, scope="session")
    else:
        reason = "no physics engine installed: pip install 'advgrasp-xsim[engines]'"
        metafunc.parametrize("xsim_engine", [pytest.param(None, marks=pytest.mark.skip(reason=reason))],
                             ids=["no-engine"], indirect=True, scope="session")


@pytest.fixture(scope="session")
def xsim_engine(request: pytest.FixtureRequest) -> str:
    """The name of one installed physics engine (the test runs once per engine)."""
    return request.param
