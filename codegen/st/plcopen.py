"""PLCopen XML (IEC 61131-10 / TC6 XML v2.01) of the emitted function blocks.

The exchange format CODESYS-family IDEs (CODESYS, TwinCAT 3, and the many
OEM tools built on CODESYS) import in one step (*Project > Import
PLCopenXML*). Each :class:`codegen.st.pou.Pou` becomes one ``<pou>``: its
sections as ``inputVars`` / ``outputVars`` / ``localVars`` / ``tempVars``
(``VAR CONSTANT`` as ``localVars constant="true"``), every variable with
its type, initial value and documentation, and the body as ST text in
``<ST><xhtml:p><![CDATA[...]]></xhtml:p></ST>``. Deterministic: the header's
date is fixed, no path or user name is written.
"""
from __future__ import annotations

from typing import Iterable
from xml.sax.saxutils import escape, quoteattr

from .pou import Pou

NAMESPACE = "http://www.plcopen.org/xml/tc6_0201"
#: Fixed creation date of the file header (the schema requires one; a real
#: date would make two exports of the same design differ).
CREATION_DATE = "2000-01-01T00:00:00"
_SECTIONS = {"VAR_INPUT": ("inputVars", ""), "VAR_OUTPUT": ("outputVars", ""),
             "VAR": ("localVars", ""), "VAR_TEMP": ("tempVars", ""),
             "VAR CONSTANT": ("localVars", ' constant="true"')}
ELEMENTARY_TYPES = frozenset({"BOOL", "LREAL", "REAL", "DINT", "UDINT", "INT", "UINT", "DWORD",
                              "WORD"})
_POU_TYPES = {"FUNCTION_BLOCK": "functionBlock", "FUNCTION": "function", "PROGRAM": "program"}


def _type(name: str) -> str:
    return f"<{name}/>" if name in ELEMENTARY_TYPES else f"<derived name={quoteattr(name)}/>"


def _pou(pou: Pou) -> list[str]:
    lines = [f"      <pou name={quoteattr(pou.name)} pouType=\"{_POU_TYPES[pou.kind]}\">",
             "        <interface>"]
    for section, variables in pou.sections:
        if not variables:
            continue
        tag, attributes = _SECTIONS[section]
        lines.append(f"          <{tag}{attributes}>")
        for variable in variables:
            lines += [f"            <variable name={quoteattr(variable.name)}>",
                      f"              <type>{_type(variable.type)}</type>"]
            if variable.initial is not None:
                lines.append("              <initialValue><simpleValue "
                             f"value={quoteattr(variable.initial)}/></initialValue>")
            if variable.doc:
                lines.append("              <documentation><xhtml:p>"
                             f"{escape(variable.doc)}</xhtml:p></documentation>")
            lines.append("            </variable>")
        lines.append(f"          </{tag}>")
    body = "\n".join(pou.body)
    if "]]>" in body:
        raise ValueError(f"{pou.name}: the body contains ']]>', which CDATA cannot hold")
    lines += ["        </interface>", "        <body>",
              f"          <ST><xhtml:p><![CDATA[{body}]]></xhtml:p></ST>", "        </body>",
              "        <documentation><xhtml:p>"
              f"{escape(pou.comment)}</xhtml:p></documentation>",
              "      </pou>"]
    return lines


def project_xml(pous: Iterable[Pou], name: str, version: str) -> str:
    """One PLCopen project file holding ``pous`` (UTF-8 text).

    ``name`` is the content header's name, ``version`` the product version
    written into the file header (what made it).
    """
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             f'<project xmlns="{NAMESPACE}" xmlns:xhtml="http://www.w3.org/1999/xhtml">',
             '  <fileHeader companyName="hydrosmc" productName="hydrosmc export st" '
             f'productVersion={quoteattr(version)} creationDateTime="{CREATION_DATE}"/>',
             f"  <contentHeader name={quoteattr(name)}>",
             "    <coordinateInfo>",
             '      <fbd><scaling x="1" y="1"/></fbd>',
             '      <ld><scaling x="1" y="1"/></ld>',
             '      <sfc><scaling x="1" y="1"/></sfc>',
             "    </coordinateInfo>",
             "  </contentHeader>",
             "  <types>", "    <dataTypes/>", "    <pous>"]
    for pou in pous:
        lines += _pou(pou)
    lines += ["    </pous>", "  </types>", "  <instances>", "    <configurations/>",
              "  </instances>", "</project>", ""]
    return "\n".join(lines)
