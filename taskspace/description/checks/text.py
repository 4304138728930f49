"""Checks on the raw URDF text, and its one parse into an XML tree.

The text is refused (:class:`~taskspace.errors.UrdfError`) before any parser runs when it
is not a string, empty, larger than :data:`MAX_URDF_BYTES`, or holds binary data or a lone
surrogate. It is then parsed once, in 64 kB chunks, by the hardened parser of
:mod:`defusedxml` with a depth and an element-count limit, so memory stays bounded. Any
``<!DOCTYPE`` (hence any ``<!ENTITY``) is refused as the parser meets it: nothing is ever
expanded or fetched, so no "billion laughs" and no external entities. A ``<!DOCTYPE``
inside a comment or a CDATA section is text, not a declaration, and is not refused.
"""

from __future__ import annotations

import functools
import re
import xml.etree.ElementTree as ET
from typing import NamedTuple

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from ...errors import UrdfError

MAX_URDF_BYTES = 16 * 1024 * 1024
"""Largest URDF accepted [bytes] (text: characters). Real arms are < 1 MB."""
MAX_XML_DEPTH = 64
"""Deepest element nesting accepted (a URDF needs about 6 levels)."""
MAX_XML_ELEMENTS = 100_000
"""Most XML elements accepted (a Panda has about 300), bounding parser memory."""

_CHUNK = 1 << 16
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")
_SURROGATE = re.compile(r"[\ud800-\udfff]")
_REFUSED = (
    "refused: taskspace never processes DOCTYPE or ENTITY declarations, so no entity is "
    "expanded and no external file or URL is read; remove the declaration (URDF does not "
    "use it)"
)


class Urdf(NamedTuple):
    """The parts of a parsed URDF the checks look at."""

    root: ET.Element
    links: list[ET.Element]
    joints: list[ET.Element]


@functools.lru_cache(maxsize=2)
def parse(text: str, source: str) -> Urdf:
    """Guard, then parse ``text`` once (cached: every check shares this parse).

    Raises
    ------
    UrdfError
        On an empty, binary, oversized (> :data:`MAX_URDF_BYTES`), too deep
        (> :data:`MAX_XML_DEPTH`) or malformed document, on any ``<!DOCTYPE``/``<!ENTITY``
        declaration, and on a root other than ``<robot>``.
    """
    guard(text, source)
    root = _xml_root(text, source)
    return Urdf(root, root.findall("link"), root.findall("joint"))


def guard(text: str, source: str) -> None:
    """Cheap refusals before any XML parser runs."""
    if not isinstance(text, str):
        raise UrdfError(f"{source}: URDF text must be str, got {type(text).__name__}")
    if len(text) > MAX_URDF_BYTES:
        raise UrdfError(
            f"{source}: {len(text) / 2**20:.1f} MiB of URDF text exceeds the limit of "
            f"{MAX_URDF_BYTES / 2**20:.0f} MiB (taskspace.description.checks.MAX_URDF_BYTES); "
            "is this the right file?"
        )
    if not text.strip():
        raise UrdfError(f"{source}: empty URDF; expected a <robot> element with links and joints")
    match = _CONTROL.search(text)
    if match is not None:
        raise UrdfError(
            f"{source}: binary data (control character U+{ord(match.group()):04X} at line "
            f"{line_of(text, match.start())}); a URDF must be XML text"
        )
    match = _SURROGATE.search(text)
    if match is not None:
        raise UrdfError(
            f"{source}: lone surrogate U+{ord(match.group()):04X} at line "
            f"{line_of(text, match.start())} is not a character; the text was decoded wrongly "
            "(a URDF file is UTF-8)"
        )


def line_of(text: str, index: int) -> int:
    """1-based line number of ``text[index]``."""
    return text.count("\n", 0, index) + 1


class _BoundedBuilder(ET.TreeBuilder):
    """A tree builder that refuses excessive depth or element count as elements arrive."""

    def __init__(self, source: str) -> None:
        super().__init__()
        self.source = source
        self.depth = self.count = 0

    def start(self, tag: str, attrs: dict[str, str]) -> ET.Element:
        self.depth, self.count = self.depth + 1, self.count + 1
        if self.depth > MAX_XML_DEPTH:
            raise UrdfError(
                f"{self.source}: XML nested deeper than {MAX_XML_DEPTH} levels (a URDF needs "
                "about 6); refused"
            )
        if self.count > MAX_XML_ELEMENTS:
            raise UrdfError(
                f"{self.source}: more than {MAX_XML_ELEMENTS} XML elements; refused as too "
                "large for a robot description"
            )
        return super().start(tag, attrs)

    def end(self, tag: str) -> ET.Element:
        self.depth -= 1
        return super().end(tag)


def _xml_root(text: str, source: str) -> ET.Element:
    """Parse in chunks with defusedxml (no DTD, no entities); return the root element."""
    parser = DefusedXMLParser(target=_BoundedBuilder(source), forbid_dtd=True)
    try:
        for start in range(0, len(text), _CHUNK):
            parser.feed(text[start : start + _CHUNK])
        root: ET.Element = parser.close()
    except DefusedXmlException:
        line = parser.parser.CurrentLineNumber
        raise UrdfError(
            f"{source}: markup declaration <!DOCTYPE at line {line} {_REFUSED}"
        ) from None
    except ET.ParseError as err:
        raise UrdfError(f"{source}: not well-formed XML ({err}){_parse_hint(str(err))}") from None
    if root.tag != "robot":
        raise UrdfError(f"{source}: root element is <{root.tag}>, expected <robot>")
    return root


def _parse_hint(message: str) -> str:
    if "no element found" in message or "unclosed token" in message:
        return "; the file looks truncated or is not XML"
    if "junk after document element" in message:
        return "; a URDF has exactly one root element, <robot>"
    if "undefined entity" in message:
        return "; URDF declares no entities: write &amp; for a literal '&'"
    if "syntax error" in message or "not well-formed" in message:
        return "; is this a URDF (XML) file?"
    return ""
