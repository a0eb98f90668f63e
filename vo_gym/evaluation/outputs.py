"""Checks that a command's output location can be written, made before any work.

A command that finds out only at the end that its ``--out`` is a file, lies under a
file, or sits on a read-only filesystem (``/proc``) has wasted the run. These checks
write (then remove) a probe file in the output's folder, or in its nearest existing
ancestor when the folder is still to be made, so every refusal the filesystem can give
(permissions, read-only mounts, virtual filesystems) is met up front and reported as a
``ValueError`` naming the option. They leave nothing behind: no folder is created.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["check_output_dir", "check_output_file"]


def _existing_ancestor(path: Path) -> Path:
    """``path`` itself if it exists, else its nearest existing ancestor."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path.cwd()  # a relative path whose every part is still to be made


def _probe(refusal: str, folder: Path) -> None:
    """Raise ``ValueError(refusal + why)`` unless a file can be made in ``folder``."""
    if not folder.is_dir():
        raise ValueError(f"{refusal}: it lies under {str(folder)!r}, which is a file")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".vo-gym-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"{refusal}: {str(folder)!r} refuses new files ({reason})") from None


def check_output_dir(out: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check that ``out`` is a writable directory, or can be made as one; return it.

    Nothing is created: the command makes the directory when it writes there.

    Raises:
        ValueError: ``out`` is an existing file, lies under a file, or its folder
            refuses new files; the message names ``flag`` and the path.
    """
    path = Path(out)
    refusal = f"{flag} {str(path)!r} is not a writable directory"
    if path.exists() and not path.is_dir():
        raise ValueError(f"{refusal}: it is an existing file")
    _probe(refusal, _existing_ancestor(path))
    return path


def check_output_file(out: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check that the file ``out`` can be written (it may exist: it will be replaced).

    Nothing is created, at ``out`` or on the way to it.

    Raises:
        ValueError: ``out`` is a directory, lies under a file, or its folder refuses
            new files; the message names ``flag`` and the path.
    """
    path = Path(out)
    refusal = f"{flag} {str(path)!r} cannot be written"
    if path.is_dir():
        raise ValueError(f"{refusal}: it is a directory")
    _probe(refusal, _existing_ancestor(path.parent))
    return path
