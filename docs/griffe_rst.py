"""Griffe extension: render the reStructuredText bits of taskspace docstrings as Markdown.

taskspace's numpy-style docstrings use a few Sphinx constructs that mkdocstrings would
show verbatim. Before rendering, this extension rewrites, in every docstring of the
package:

* roles ``:class:`~taskspace.Result```, ``:meth:`title <target>``` (and ``:func:``,
  ``:mod:``, ``:attr:``, ``:data:``, ``:exc:``, ``:obj:``) into cross-references to the
  rendered API page (optional: a target that is not rendered stays plain code);
* ``.. math::`` blocks into ``$$ … $$`` (pymdownx.arithmatex, MathJax);
* ``.. code-block:: lang`` into fenced code blocks;
* simple RST tables (``=====  =====`` borders) into fenced text blocks, so their
  alignment survives;
* a paragraph ending in ``::`` (an RST literal block follows) into one ending in ``:``;
* ``[a, b] [m]`` (a value and its unit) so that Markdown does not read a reference link.

Used by ``mkdocs.yml`` (``extensions: [docs/griffe_rst.py:RstToMarkdown]``).
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|meth|func|mod|attr|data|exc|obj|const):`([^`]+)`")
_EXPLICIT = re.compile(r"^(.*?)\s*<([^<>]+)>$")
_DIRECTIVE = re.compile(r"^(?P<indent>\s*)\.\. (?P<name>math|code-block)::\s*(?P<arg>.*)$")
_BORDER = re.compile(r"^\s*=+(?:\s+=+)+\s*$")


class RstToMarkdown(griffe.Extension):
    """Rewrite Sphinx roles, directives and tables in taskspace docstrings (module doc)."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if pkg.name != "taskspace":
            return
        for obj in _walk(pkg):
            if obj.docstring is not None:
                obj.docstring.value = convert(obj.docstring.value, obj, loader)


def _walk(obj: griffe.Object) -> list[griffe.Object]:
    found = [obj]
    for member in obj.members.values():
        if member.is_alias:
            continue
        found.extend(_walk(member))  # type: ignore[arg-type]
    return found


def convert(text: str, obj: Any = None, loader: Any = None) -> str:
    """The Markdown form of one docstring."""
    out, fenced = [], False
    lines = _blocks(text.splitlines())
    for k, line in enumerate(lines):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        heading = k + 1 < len(lines) and re.fullmatch(r"\s*-{3,}\s*", lines[k + 1]) is not None
        if fenced or heading:  # code and section titles: a role becomes its bare title
            out.append(_ROLE.sub(lambda m: _title_and_target(m.group(1))[0], line))
        else:
            line = _escape_reference_links(line)
            out.append(_ROLE.sub(lambda m: _role(m.group(1), obj, loader), line))
    return "\n".join(out)


def _escape_reference_links(line: str) -> str:
    """``[L1, L2] [m]`` is a unit, not a Markdown reference link: escape the second ``[``."""
    parts = re.split(r"(`[^`]*`)", line)
    for k in range(0, len(parts), 2):  # outside inline code
        parts[k] = re.sub(r"\](\s?)\[", r"]\1\\[", parts[k])
    return "".join(parts)


def _blocks(lines: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    fence_open = False
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            fence_open = not fence_open
        if fence_open:
            out.append(line)
            i += 1
            continue
        directive = _DIRECTIVE.match(line)
        if directive:
            indent, name, arg = directive["indent"], directive["name"], directive["arg"].strip()
            body, i = _indented_body(lines, i + 1, len(indent))
            if name == "math":
                out.extend(_math(indent, ([arg] if arg else []) + body))
            else:
                out.extend([f"{indent}```{arg}", *(indent + c for c in body), f"{indent}```"])
            continue
        if _BORDER.match(line):
            end = _table_end(lines, i)
            if end is not None:
                out.extend(["", *_table(lines[i : end + 1]), ""])
                i = end + 1
                continue
        if line.rstrip().endswith("::") and not line.strip().startswith(".."):
            stripped = line.rstrip()[:-2].rstrip()
            line = stripped + ":" if stripped else ""
        out.append(line)
        i += 1
    return out


def _math(indent: str, content: list[str]) -> list[str]:
    """One ``$$`` block per paragraph of a math directive (arithmatex blocks hold no blank line)."""
    out: list[str] = []
    paragraph: list[str] = []
    for line in [*content, ""]:
        if line.strip():
            paragraph.append(indent + line)
        elif paragraph:
            out.extend(["", f"{indent}$$", *paragraph, f"{indent}$$", ""])
            paragraph = []
    return out


def _indented_body(lines: list[str], start: int, indent: int) -> tuple[list[str], int]:
    """Lines after a directive that are blank or indented deeper than it, dedented."""
    j = start
    body: list[str] = []
    while j < len(lines):
        line = lines[j]
        if line.strip() and len(line) - len(line.lstrip()) <= indent:
            break
        body.append(line)
        j += 1
    while body and not body[-1].strip():
        body.pop()
        j -= 1
    while body and not body[0].strip():
        body.pop(0)
    deeper = [len(b) - len(b.lstrip()) for b in body if b.strip()]
    cut = min(deeper) if deeper else 0
    return [b[cut:] for b in body], j


def _table_end(lines: list[str], start: int) -> int | None:
    """Index of the closing border of the simple table whose first border is ``start``."""
    for j in range(start + 1, len(lines)):
        if _BORDER.match(lines[j]) and (j + 1 == len(lines) or not lines[j + 1].strip()):
            return j
        if not lines[j].strip():
            return None
    return None


def _table(lines: list[str]) -> list[str]:
    """A Markdown table from an RST simple table (borders, optional header, rows)."""
    border = lines[0]
    indent = len(border) - len(border.lstrip())
    starts = [m.start() for m in re.finditer(r"=+", border)]
    borders = [k for k, line in enumerate(lines) if _BORDER.match(line)]
    header_end = borders[1] if len(borders) > 2 else None

    def cells(line: str) -> list[str]:
        bounds = [*starts[1:], None]
        return [line[a:b].strip() for a, b in zip(starts, bounds, strict=True)]

    def rows(chunk: list[str]) -> list[list[str]]:
        found: list[list[str]] = []
        for line in chunk:
            if not line.strip() or _BORDER.match(line):
                continue
            row = cells(line)
            if found and not row[0]:  # continuation line: first column empty
                found[-1] = [f"{a} {b}".strip() for a, b in zip(found[-1], row, strict=True)]
            else:
                found.append(row)
        return found

    if header_end is None:
        head, body = [[""] * len(starts)], rows(lines[1:-1])
    else:
        head, body = rows(lines[1:header_end]), rows(lines[header_end + 1 : -1])
    pad = " " * indent

    def fmt(row: list[str]) -> str:
        return pad + "| " + " | ".join(c.replace("|", "\\|") for c in row) + " |"

    return [fmt(head[0]), pad + "|" + " --- |" * len(starts), *(fmt(r) for r in body)]


def _title_and_target(content: str) -> tuple[str, str]:
    explicit = _EXPLICIT.match(content)
    if explicit:
        return explicit.group(1), explicit.group(2).lstrip("~").strip()
    target = content.lstrip("~").strip()
    return (target.rsplit(".", 1)[-1] if content.startswith("~") else target), target


def _role(content: str, obj: Any, loader: Any) -> str:
    title, target = _title_and_target(content)
    code = f"<code>{html.escape(title)}</code>"
    identifier = _resolve(target, obj, loader)
    if identifier is None:
        return code
    return f'<autoref identifier="{html.escape(identifier)}" optional>{code}</autoref>'


def _resolve(target: str, obj: Any, loader: Any) -> str | None:
    """Canonical path of ``target`` seen from ``obj`` (its scopes, then the package)."""
    if loader is None:
        return None
    candidates = []
    scope = obj
    while scope is not None:
        candidates.append(f"{scope.path}.{target}")
        scope = scope.parent
    candidates += [target, f"taskspace.{target}"]
    for path in candidates:
        if not path.startswith("taskspace"):
            continue
        try:
            found = loader.modules_collection[path]
        except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            continue
        try:
            return found.final_target.path if found.is_alias else found.path
        except (griffe.AliasResolutionError, griffe.CyclicAliasError):
            return path
    return None
