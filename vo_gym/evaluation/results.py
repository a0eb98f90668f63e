"""An evaluation's files: the resumable episode log and reading results back.

``run.json`` holds the run's configuration, ``episodes.jsonl`` one JSON line per finished
episode (appended, flushed and fsynced as episodes finish, so an interrupted run keeps
them), ``traces/seed_<seed>.npz`` the recorded traces. :func:`load_results` reads them.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

from vo_gym.evaluation.records import EpisodeRecord, EpisodeTrace, EvaluationResult, summarize
from vo_gym.evaluation.store import json_safe, write_atomic, write_json

__all__ = ["EpisodeLog", "load_results"]

logger = logging.getLogger(__name__)

_JSONL = "episodes.jsonl"
_RUN = "run.json"
_RESUME_KEYS = ("policy", "env", "reset_options", "max_steps")


def _read_jsonl(path: Path) -> dict[int, EpisodeRecord]:
    """seed -> record of the well-formed lines (a torn last line is skipped)."""
    found: dict[int, EpisodeRecord] = {}
    if not path.exists():
        return found
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = EpisodeRecord.from_dict(json.loads(line))
        except (ValueError, TypeError, KeyError) as exc:
            logger.warning("%s:%d unreadable episode line skipped (%s)", path, number, exc)
            continue
        found[record.seed] = record
    return found


def _trace_path(out: Path, seed: int) -> Path:
    return out / "traces" / f"seed_{seed}.npz"


def load_results(out_dir: str | os.PathLike[str]) -> EvaluationResult:
    """Read an evaluation's finished episodes (and traces) back from ``out_dir``."""
    out = Path(out_dir)
    records = _read_jsonl(out / _JSONL)
    if not records:
        raise ValueError(f"out_dir {str(out)!r} holds no finished episodes ({_JSONL})")
    config = json.loads((out / _RUN).read_text()) if (out / _RUN).exists() else {}
    ordered = [records[s] for s in sorted(records)]
    traces = {
        s: EpisodeTrace.load(_trace_path(out, s)) for s in records if _trace_path(out, s).exists()
    }
    return EvaluationResult(ordered, summarize(ordered), traces, config)


class EpisodeLog:
    """Appends each finished episode to ``episodes.jsonl`` (flushed and fsynced)."""

    def __init__(self, out: Path, config: dict[str, Any], resume: bool, record: bool) -> None:
        self.out = out
        self.record = record
        out.mkdir(parents=True, exist_ok=True)
        path = out / _JSONL
        run_file = out / _RUN
        self.done: dict[int, EpisodeRecord] = {}
        self.traces: dict[int, EpisodeTrace] = {}
        if resume and path.exists():
            if run_file.exists():
                previous = json.loads(run_file.read_text())
                changed = [k for k in _RESUME_KEYS if previous.get(k) != json_safe(config.get(k))]
                if changed:
                    detail = ", ".join(
                        f"{k}: {previous.get(k)!r} -> {json_safe(config.get(k))!r}" for k in changed
                    )
                    raise ValueError(
                        f"resume: out_dir {str(out)!r} holds a different run ({detail}); "
                        "use another out_dir or resume=False"
                    )
            self.done = _read_jsonl(path)
            if record:
                for seed in list(self.done):
                    trace_file = _trace_path(out, seed)
                    if trace_file.exists():
                        self.traces[seed] = EpisodeTrace.load(trace_file)
                    else:
                        del self.done[seed]  # no trace: run it again
        elif path.exists():
            logger.info("%s exists and resume is off: starting a fresh log", path)
        # Rewrite the log with the readable lines only, then append to it.
        lines = "".join(self._line(self.done[s]) for s in sorted(self.done))
        write_atomic(path, lines)
        write_json(run_file, config)
        self._fh = path.open("a", encoding="utf-8")

    @staticmethod
    def _line(record: EpisodeRecord) -> str:
        return json.dumps(json_safe(record.to_dict())) + "\n"

    def add(self, record: EpisodeRecord, trace: EpisodeTrace | None) -> None:
        if trace is not None:
            trace.save(_trace_path(self.out, record.seed))
        self._fh.write(self._line(record))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()
