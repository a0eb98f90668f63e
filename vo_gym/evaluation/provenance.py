"""Where a result file came from: the command, the UTC date, the commit and the version.

Every experiment and suite writes a ``provenance.json`` beside its results with
:func:`write_provenance`; the documentation's result pages read it back
(:func:`read_provenance`) to say which command made the numbers they show, when, and on
which commit. A later step on the same directory (a ``benchmark report`` after its
``benchmark run``) is appended: the file keeps every step, oldest first.

::

    {"steps": [{"command": "vo-gym experiment seed --out results/seed",
                "date": "2026-12-23T20:01:02Z", "commit": "6f4350a",
                "vo_gym_version": "0.1.0", "python": "3.11.7"}]}
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime
import json
import logging
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from vo_gym.evaluation.store import write_json

__all__ = [
    "PROVENANCE_FILE",
    "command_line",
    "git_commit",
    "provenance",
    "read_provenance",
    "recorded_command",
    "write_provenance",
]

PROVENANCE_FILE = "provenance.json"
"""The record's name in an output directory."""

_PACKAGE = Path(__file__).resolve().parents[1]
_REPO_ROOT = _PACKAGE.parent
_RL_CLI = _PACKAGE / "rl" / "cli.py"
_MAIN_CLI = _PACKAGE / "cli" / "__main__.py"  # ``python -m vo_gym.cli``: the ``vo-gym`` command

log = logging.getLogger(__name__)

_COMMAND: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "vo_gym_provenance_command", default=None
)


@contextlib.contextmanager
def recorded_command(command: str) -> Iterator[None]:
    """Within the block, a step records ``command`` (the command line ``vo-gym``'s
    ``main`` was given, which need not be this process's ``sys.argv``)."""
    token = _COMMAND.set(command)
    try:
        yield
    finally:
        _COMMAND.reset(token)


def git_commit() -> str | None:
    """The source checkout's HEAD commit (plus "+dirty" if it has changes), or None
    (an installed package outside a checkout, or no git)."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=_REPO_ROOT, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def command_line() -> str:
    """This process's command line, as typed: ``python -m vo_gym.rl.cli ...``,
    ``python script.py ...`` or ``vo-gym train ...`` (also for ``python -m vo_gym.cli``,
    which is the same program; not the path of the file it ran from)."""
    argv0 = sys.argv[0] if sys.argv else ""
    program = Path(argv0).resolve()
    if program == _RL_CLI:
        return shlex.join(["python", "-m", "vo_gym.rl.cli", *sys.argv[1:]])
    if program == _MAIN_CLI:
        return shlex.join(["vo-gym", *sys.argv[1:]])
    if argv0.endswith(".py") or argv0 in ("", "-c"):
        return shlex.join(["python", *sys.argv])
    return shlex.join([Path(argv0).name, *sys.argv[1:]])


def provenance(command: str | None = None) -> dict[str, Any]:
    """One step's record: ``command`` (default: the one set by :func:`recorded_command`,
    else this process's, :func:`command_line`), the UTC date to the second, the commit and
    the vo-gym and Python versions."""
    from vo_gym import __version__

    if command is None:
        command = _COMMAND.get() or command_line()
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    return {
        "command": command,
        "date": now.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "commit": git_commit(),
        "vo_gym_version": __version__,
        "python": platform.python_version(),
    }


def read_provenance(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The steps recorded for a result directory (or a ``provenance.json`` itself), oldest
    first; ``[]`` if there is no record."""
    path = Path(path)
    if path.is_dir():
        path = path / PROVENANCE_FILE
    if not path.is_file():
        return []
    data = json.loads(path.read_text(encoding="utf-8"))
    steps = data.get("steps") if isinstance(data, Mapping) else None
    if not isinstance(steps, list):
        raise ValueError(f"{path}: not a provenance record (no 'steps' list)")
    return steps


def write_provenance(
    out_dir: str | os.PathLike[str],
    command: str | None = None,
    **extra: Any,
) -> Path:
    """Append this step (:func:`provenance`, plus ``extra`` fields such as the episodes
    run) to ``out_dir/provenance.json``, atomically; returns the file's path."""
    out = Path(out_dir)
    try:
        steps = read_provenance(out)
    except (ValueError, json.JSONDecodeError) as exc:
        log.warning("replacing an unreadable %s: %s", out / PROVENANCE_FILE, exc)
        steps = []
    step = {**provenance(command), **extra}
    return write_json(out / PROVENANCE_FILE, {"steps": [*steps, step]})
