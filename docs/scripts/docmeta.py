"""What the generated pages read from the code: docstring units, probed ranges, tables.

Nothing here is written by hand per env or planner: units come from the ``Attributes:``
(dataclasses) or ``Args:`` (constructors) sections of the docstrings, ranges from the
error message the validator raises for a value that no range admits (NaN, then a pair of
NaNs), defaults from the dataclass or the signature.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import inspect
import math
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType
from typing import Any


def load_script(name: str) -> ModuleType:
    """A module of ``docs/scripts`` by file name (the folder is not a package)."""
    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"vo_gym_docs_{name}", path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


griffe_docstrings = load_script("griffe_docstrings")

__all__ = [
    "FieldRow",
    "config_rows",
    "markdown_docstring",
    "markdown_table",
    "parameter_rows",
    "probe_range",
    "section_entries",
    "unit_of",
]

_ENTRY = re.compile(
    r"^(?P<names>\*?\*?[A-Za-z_][\w]*(?:,\s*[A-Za-z_]\w*)*)\s*(?:\([^)]*\))?:\s?(?P<text>.*)$"
)
_SPLIT = re.compile(r"(?<=\.)\s+(?=[a-z_]\w*(?:,\s*[a-z_]\w*)*:\s)")
_INTERVAL = re.compile(r"^\s*-?(?:[\d.]+|inf)\s*,")
_RANGE = re.compile(
    r"must be (?:a real number |an integer )?in (?P<span>[\[(][^\])]*[\])])"
    r"|must be one of (?P<choices>\[[^\]]*\])"
    r"|must be (?P<bool>a bool)"
)


@dataclasses.dataclass(frozen=True)
class FieldRow:
    """One row of an options table."""

    name: str
    unit: str
    default: str
    allowed: str
    doc: str


def section_entries(doc: str | None, section: str) -> dict[str, str]:
    """``name -> text`` of a Google-style section (``Attributes``, ``Args``) of ``doc``.

    ``a, b: text`` gives both names the text; ``x: [m]. y: count.`` on one line is split
    into two entries.
    """
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, str] = {}
    inside, indent, current = False, None, None
    for line in lines:
        if line.strip() == f"{section}:":
            inside, indent, current = True, None, None
            continue
        if not inside:
            continue
        if not line.strip():
            continue
        depth = len(line) - len(line.lstrip())
        if depth == 0:
            inside = False
            continue
        if indent is None:
            indent = depth
        if depth == indent and _ENTRY.match(line.strip()):
            for part in _SPLIT.split(line.strip()):
                match = _ENTRY.match(part)
                if match is None:
                    if current is not None:
                        for name in current:
                            out[name] += " " + part
                    continue
                current = [n.strip() for n in match["names"].split(",")]
                for name in current:
                    out[name] = match["text"].strip()
        elif current is not None:
            for name in current:
                out[name] += " " + line.strip()
    return out


def unit_of(text: str) -> str:
    """The first ``[unit]`` of a field's description that is not an interval, or "—"."""
    for content in re.findall(r"\[([^\[\]]+)\]", text):
        if not _INTERVAL.match(content):
            return content.split(",")[0].strip()
    return "—"


def probe_range(build: Callable[[Any], Any]) -> str:
    """The allowed values of one field, read from the error ``build(bad)`` raises.

    ``build`` makes the object with the field set to its argument. NaN is tried first, then
    ``(nan, nan)`` (for a (min, max) pair, whose message bounds each end). "—" when
    neither is refused with a message stating a range, a choice or a type.
    """
    for bad in (math.nan, (math.nan, math.nan)):
        try:
            build(bad)
        except Exception as exc:  # the validator's own error, whichever type it is
            match = _RANGE.search(str(exc))
            if match is None:
                continue
            pair = "[0] must" in str(exc)
            if match["span"]:
                text = match["span"].replace("inf", "∞")
                return f"each in {text}, min ≤ max" if pair else text
            if match["choices"]:
                return "one of " + ", ".join(
                    f"`{c.strip()}`"
                    for c in match["choices"].strip("[]").replace("'", "").split(",")
                )
            return "bool"
    return "—"


def _default_text(value: Any) -> str:
    if isinstance(value, float):
        if math.isinf(value):
            return "∞" if value > 0 else "−∞"
        return f"{value:g}"
    if isinstance(value, tuple):
        return (
            "("
            + ", ".join(_default_text(v) for v in value)
            + ("," if len(value) == 1 else "")
            + ")"
        )
    return repr(value)


def _doc_of(cls: type, section: str = "Attributes") -> dict[str, str]:
    """Attribute texts of ``cls``, the nearest class in its MRO winning."""
    merged: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        merged.update(section_entries(klass.__dict__.get("__doc__"), section))
    return merged


def config_rows(
    cls: type, prefix: str = "", build: Callable[..., Any] | None = None
) -> Iterator[FieldRow]:
    """Rows of a frozen config dataclass, nested dataclass fields expanded (``robot.radius``).

    ``build(**{name: value})`` makes the config with one field set (default: ``cls``).
    """
    build = build or cls
    docs = _doc_of(cls)
    instance = cls()
    for f in dataclasses.fields(cls):
        value = getattr(instance, f.name)
        doc = one_line(docs.get(f.name, ""))
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from config_rows(type(value), prefix=f"{prefix}{f.name}.")
            continue
        allowed = probe_range(lambda bad, name=f.name: build(**{name: bad}))
        yield _row(f"{prefix}{f.name}", value, _default_text(value), allowed, doc)


def parameter_rows(
    func: Callable[..., Any],
    doc: str | None,
    skip: tuple[str, ...],
    build: Callable[..., Any] | None,
) -> Iterator[FieldRow]:
    """Rows of a constructor's keyword parameters (units from ``doc``'s ``Args:``)."""
    docs = section_entries(doc, "Args")
    for name, param in inspect.signature(func).parameters.items():
        if name in skip or param.kind in (param.VAR_KEYWORD, param.VAR_POSITIONAL):
            continue
        text = one_line(docs.get(name, ""))
        default = "required" if param.default is param.empty else _default_text(param.default)
        allowed = "—"
        if build is not None:
            allowed = probe_range(lambda bad, name=name: build(**{name: bad}))
        yield _row(name, param.default, default, allowed, text)


def _row(name: str, value: Any, default: str, allowed: str, doc: str) -> FieldRow:
    """A row; a bool has no unit, and is a bool where the validator does not say."""
    if isinstance(value, bool):
        return FieldRow(name, "—", default, "bool" if allowed == "—" else allowed, doc)
    return FieldRow(name, unit_of(doc), default, allowed, doc)


def one_line(text: str) -> str:
    """``text`` with reST roles and literals turned into Markdown code, on one line."""
    return markdown_inline(" ".join(text.split()))


def markdown_inline(text: str) -> str:
    """reST ``:role:`~a.b.c``` and double-backtick literals as Markdown code spans."""
    text = re.sub(
        r":\w+:`~?([^`]+)`", lambda m: f"`{m[1].split('.')[-1] if '~' in m[0] else m[1]}`", text
    )
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def markdown_docstring(doc: str | None, heading_level: int = 2, owner: type | None = None) -> str:
    """A docstring as Markdown: dedented, ``## Section`` headings moved to ``heading_level``.

    With ``owner``, a base class's docstring appended to it (``__doc__ = own + base``) is
    dedented on its own.
    """
    doc = doc or ""
    for base in owner.__mro__[1:] if owner is not None else ():
        if base.__doc__ and base.__doc__ in doc:
            doc = doc.replace(base.__doc__, inspect.cleandoc(base.__doc__))
    text = griffe_docstrings.markdown(inspect.cleandoc(doc))
    out = []
    fence = False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        if not fence and line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            line = "#" * (heading_level + level - 2) + line[level:]
        out.append(line)
    return "\n".join(out)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(rows: list[FieldRow]) -> str:
    """The options table: name, unit, default, allowed values, description."""
    lines = ["| name | unit | default | allowed | description |", "|---|---|---|---|---|"]
    for r in rows:
        cells = (
            f"`{r.name}`",
            _cell(r.unit),
            f"`{_cell(r.default)}`",
            _cell(r.allowed),
            _cell(r.doc),
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
