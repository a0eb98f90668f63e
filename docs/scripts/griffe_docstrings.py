"""A griffe extension: reads the project's docstring conventions as Google style.

The docstrings are written for ``help()`` and the source: reST roles and literals
(``:class:`~a.B```, double backticks), grouped entries (``rings, spokes: text`` in
``Args:``/``Attributes:``) and units in brackets after an interval (``[0, tau] [s]``, which
Markdown would read as a reference link). Before mkdocstrings renders a docstring this
turns roles into code spans, splits grouped entries into one per name, and escapes a
bracket that follows a closing one. A section with an entry that names no single field
(``robot_position (T+1, 2) [m], robot_velocity ...: text``) is shown as a list under the
section's title instead of being parsed. Only the rendered text changes, never the code.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?\w+:`(~?)([^`]+)`")
_SECTIONS = ("Args:", "Arguments:", "Attributes:", "Parameters:", "Raises:")
_GROUP = re.compile(r"^(\s+)([A-Za-z_]\w*(?:,\s*[A-Za-z_]\w*)+):(\s.*)?$")
_ENTRY = re.compile(r"^\*{0,2}[A-Za-z_]\w*(?:\s*\([^)]*\))?:(\s|$)")


_CODE = re.compile(r"(`+[^`]*`+)")
_ITEM = re.compile(r"^(\s*)[-*] ")


def outside_code(line: str, fix: Any) -> str:
    """``line`` with ``fix`` applied to the parts outside Markdown code spans."""
    return "".join(p if p.startswith("`") else fix(p) for p in _CODE.split(line))


def _text_fixes(text: str) -> str:
    text = _ROLE.sub(_role, text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    return outside_code(text, _plain_fixes)


def _plain_fixes(text: str) -> str:
    # a unit after an interval, "[0, tau] [s]", is not a reference link
    text = re.sub(r"\]([ \t]*)\[", r"]\1\\[", text)
    # "r̃_j": an underscore after a non-ASCII letter would open emphasis
    return re.sub(r"(?<![A-Za-z0-9_\\])_(?=\S)", r"\\_", text)


def list_continuations(lines: list[str]) -> list[str]:
    """Indent the continuation lines of ``- item`` lists to the 4 spaces Markdown wants.

    The docstrings continue a list item two spaces in, under its text; Python-Markdown
    needs four to keep a second paragraph (or a code span on its own line) in the item.
    """
    out: list[str] = []
    marker: int | None = None
    for line in lines:
        item = _ITEM.match(line)
        depth = len(line) - len(line.lstrip())
        if item:
            marker = len(item[1])
        elif line.strip() and marker is not None:
            if depth <= marker:
                marker = None
            elif depth < marker + 4:
                line = " " * (marker + 4) + line.lstrip()
        out.append(line)
    return out


def _role(match: re.Match[str]) -> str:
    target = match[2]
    return f"`{target.split('.')[-1] if match[1] else target}`"


def _free_form_sections(lines: list[str], always: bool = False) -> list[str]:
    """Sections whose entries are not all ``name: text`` (with ``always``: every section)
    become a titled bullet list."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.strip() not in _SECTIONS or (line and line[0].isspace()):
            out.append(line)
            i += 1
            continue
        j = i + 1
        while j < len(lines) and (not lines[j].strip() or lines[j][0].isspace()):
            j += 1
        body = lines[i + 1 : j]
        indents = [len(b) - len(b.lstrip()) for b in body if b.strip()]
        top = min(indents, default=0)
        entries = [b.strip() for b in body if b.strip() and len(b) - len(b.lstrip()) == top]
        if not always and all(_ENTRY.match(e) for e in entries):
            out.extend(lines[i:j])
        else:
            out.extend([f"**{line.strip().rstrip(':')}:**", ""])
            for b in body:
                if not b.strip():
                    continue
                depth = len(b) - len(b.lstrip())
                out.append(("- " if depth == top else "  ") + b.strip())
            out.append("")
        i = j
    return out


def convert(text: str) -> str:
    """``text`` with the conventions above rewritten for Markdown and Google-style parsing."""
    out: list[str] = []
    section = False
    fence = False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("```"):
            fence = not fence
        if fence:
            out.append(line)
            continue
        if stripped in _SECTIONS:
            section = True
        elif line and not line[0].isspace():
            section = False
        line = _text_fixes(line)
        group = _GROUP.match(line) if section else None
        if group:
            indent, names, rest = group[1], group[2], group[3] or ""
            out.extend(f"{indent}{name.strip()}:{rest}" for name in names.split(","))
            continue
        out.append(line)
    return "\n".join(_free_form_sections(_outside_sections(out, list_continuations)))


def _outside_sections(lines: list[str], fix: Any) -> list[str]:
    """``fix`` applied to the runs of lines that are not a Google-style section."""
    out: list[str] = []
    run: list[str] = []
    inside = False
    for line in lines:
        if line.strip() in _SECTIONS and not line[:1].isspace():
            out.extend(fix(run))
            run, inside = [], True
            out.append(line)
        elif inside and (not line.strip() or line[:1].isspace()):
            out.append(line)
        else:
            inside = False
            run.append(line)
    out.extend(fix(run))
    return out


def markdown(text: str) -> str:
    """A docstring as Markdown for a page written by hand: :func:`convert`, then every
    Google-style section as a titled list (not parsed by griffe there)."""
    return "\n".join(_free_form_sections(convert(text).splitlines(), always=True))


class ProjectDocstrings(griffe.Extension):
    """Rewrite every docstring with :func:`convert` as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
