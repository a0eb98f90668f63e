"""Suite-wide hooks: in CI a skipped import of a required dependency is a failure.

``make install`` installs every extra (``dev``, ``viz``, ``video``, ``rl``,
``notebooks``), so in CI (environment variable ``CI`` set to anything but ``""``,
``0`` or ``false``) a test or module skipped by ``pytest.importorskip`` means a
broken install, not an optional feature: it is reported as a failure. Locally such
skips stay skips.
"""

from __future__ import annotations

import os
from collections.abc import Generator

import pytest

# pytest.importorskip's reason starts with this
_IMPORT_SKIP = "could not import"


def in_ci() -> bool:
    """The suite runs in CI (``CI`` set, and not to ``0``/``false``)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def _skip_reason(report: pytest.CollectReport | pytest.TestReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_import_skip(report: pytest.CollectReport | pytest.TestReport) -> None:
    reason = _skip_reason(report)
    if report.skipped and in_ci() and _IMPORT_SKIP in reason:
        report.outcome = "failed"
        report.longrepr = f"a required dependency is missing in CI (CI is set): {reason}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    _fail_import_skip(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(
    collector: pytest.Collector,
) -> Generator[None, pytest.CollectReport, pytest.CollectReport]:
    report = yield
    _fail_import_skip(report)
    return report
