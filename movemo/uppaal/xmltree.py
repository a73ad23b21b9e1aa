"""A minimal XML tree with source positions, read with the standard library's expat.

``xml.etree`` keeps no line numbers; every construct movemo cannot translate is reported
as ``file:line:col``, exact inside a label's text even across ``&lt;`` entities. Entity
declarations and references to undeclared entities (which expat would skip) are errors;
no external DTD is fetched; text is joined once per element (linear time).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any
from xml.parsers import expat

from movemo.errors import ModelError, SourcePos
from movemo.limits import MAX_XML_BYTES

__all__ = ["XNode", "TextOrigin", "parse_xml", "parsed", "MAX_XML_BYTES"]


@dataclass
class TextOrigin:
    """Maps an offset in a decoded text to its position in the XML file."""

    starts: list[int] = field(default_factory=list)        # decoded offsets of the chunks
    positions: list[SourcePos] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)

    def add(self, offset: int, pos: SourcePos, text: str) -> None:
        self.starts.append(offset)
        self.positions.append(pos)
        self.texts.append(text)

    def at(self, offset: int) -> SourcePos:
        if not self.starts:
            return SourcePos()
        i = max(0, bisect.bisect_right(self.starts, offset) - 1)
        pos, chunk, rel = self.positions[i], self.texts[i], offset - self.starts[i]
        rel = min(rel, len(chunk))
        nl = chunk.count("\n", 0, rel)
        if nl == 0:
            return pos.shifted(0, rel)
        return pos.shifted(nl, rel - chunk.rfind("\n", 0, rel) - 1)

    @property
    def start(self) -> SourcePos:
        return self.at(0)


@dataclass
class XNode:
    tag: str
    attrib: dict[str, str]
    pos: SourcePos
    children: list[XNode] = field(default_factory=list)
    text: str = ""
    origin: TextOrigin = field(default_factory=TextOrigin)
    _parts: list[str] = field(default_factory=list, repr=False, compare=False)
    _length: int = field(default=0, repr=False, compare=False)

    def find(self, tag: str) -> XNode | None:
        return next((c for c in self.children if c.tag == tag), None)

    def findall(self, tag: str) -> list[XNode]:
        return [c for c in self.children if c.tag == tag]

    def ref(self, tag: str) -> str:
        """The ``ref`` attribute of the child ``tag`` (``<source ref="id2"/>``), "" if none."""
        node = self.find(tag)
        return "" if node is None else node.attrib.get("ref", "")

    def label(self, kind: str) -> XNode | None:
        """The child ``<label kind="...">`` (of a location or a transition), or None."""
        return next((c for c in self.children if c.tag == "label" and c.attrib.get("kind") == kind), None)

    @property
    def text_pos(self) -> SourcePos:
        return self.origin.start if self.origin.starts else self.pos


def parsed(node: XNode | None, parse: Callable[[str, TextOrigin], Any], default: Any = None) -> Any:
    """``parse`` of a node's text (positions in the file), or ``default`` where it is absent or blank."""
    return parse(node.text, node.origin) if node is not None and node.text.strip() else default


def parse_xml(data: bytes | str, file: str) -> XNode:
    """Parse an XML document into :class:`XNode` s with positions.

    Raises:
        ModelError: malformed XML (with expat's line and column) or entity declarations.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_XML_BYTES:
        raise ModelError(f"XML file too large ({len(data)} bytes)", SourcePos(file))
    p = expat.ParserCreate()
    p.buffer_text = False
    p.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[XNode] = []
    root: list[XNode] = []

    def here() -> SourcePos:
        return SourcePos(file, p.CurrentLineNumber, p.CurrentColumnNumber + 1)

    def start(tag, attrib):
        node = XNode(tag, dict(attrib), here())
        if stack:
            stack[-1].children.append(node)
        else:
            root.append(node)
        stack.append(node)

    def end(tag):
        node = stack.pop()
        node.text, node._parts = "".join(node._parts), []

    def chars(text):
        if stack:
            node = stack[-1]
            node.origin.add(node._length, here(), text)
            node._parts.append(text)  # joined once at the end tag: += would be quadratic
            node._length += len(text)

    def entity_decl(*args):
        raise ModelError("entity declarations (<!ENTITY ...>) are not allowed in UPPAAL files", here())

    def skipped_entity(name, is_parameter_entity):
        raise ModelError(f"undefined entity &{name}; (only &lt; &gt; &amp; &quot; &apos; and character "
                         "references are allowed)", here())

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.CharacterDataHandler = chars
    p.EntityDeclHandler = entity_decl
    p.SkippedEntityHandler = skipped_entity
    try:
        p.Parse(data, True)
    except expat.ExpatError as e:
        raise ModelError(f"malformed XML: {expat.ErrorString(e.code)}",
                         SourcePos(file, e.lineno, e.offset + 1)) from None
    if not root:
        raise ModelError("empty XML document", SourcePos(file))
    return root[0]
