"""A program organisation unit (POU) of IEC 61131-3, and its Structured Text text.

One :class:`Pou` is the single description of a function block: the ``.st``
file (:func:`st_text`) and its PLCopen XML entry (``codegen.st.plcopen``) are
both printed from it, so the two cannot disagree.

What is written, and why (blark 0.8.3 and CODESYS/TwinCAT read it; see
docs/export.md): one declaration per line, a comment after it in ``(* *)``,
no pragmas, no expression initialisers, no methods, ``;`` after every
statement, ``END_IF;`` closed. Names are checked to be unique ignoring
case (ST identifiers are case-insensitive) and to be no keyword.
"""
from __future__ import annotations

import re
import textwrap
from dataclasses import dataclass

#: Declaration sections, in the order they are printed.
SECTIONS = ("VAR_INPUT", "VAR_OUTPUT", "VAR", "VAR_TEMP", "VAR CONSTANT")
_IDENTIFIER = re.compile(r"^[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*$")
#: Keywords and standard names an emitted identifier may not take (upper case).
RESERVED = frozenset(
    "ABS AND BOOL BY CASE CONSTANT DINT DO DWORD ELSE ELSIF END_CASE END_FOR END_FUNCTION "
    "END_FUNCTION_BLOCK END_IF END_VAR END_WHILE EXIT EXPT FALSE FOR FUNCTION FUNCTION_BLOCK IF "
    "INT LIMIT LREAL MAX MIN MOD NOT OF OR REAL REPEAT RETURN SEL SQRT THEN TO TRUE UDINT UNTIL "
    "VAR VAR_INPUT VAR_OUTPUT VAR_TEMP WHILE XOR".split())


@dataclass(frozen=True)
class Variable:
    """One declared variable: name, IEC type, optional initial value and comment."""

    name: str
    type: str
    doc: str | None = None
    initial: str | None = None


@dataclass(frozen=True)
class Pou:
    """A function block: name, header comment, declaration sections and body lines.

    ``sections`` maps a section of :data:`SECTIONS` to its variables; ``body``
    holds the statement lines (already indented where nested).
    """

    name: str
    comment: str
    sections: tuple[tuple[str, tuple[Variable, ...]], ...]
    body: tuple[str, ...]
    kind: str = "FUNCTION_BLOCK"

    def __post_init__(self) -> None:
        check_names([self.name, *(v.name for _, variables in self.sections for v in variables)],
                    self.name)
        for section, _ in self.sections:
            if section not in SECTIONS:
                raise ValueError(f"{self.name}: unknown declaration section {section!r}")

    def variables(self, section: str) -> tuple[Variable, ...]:
        """The variables of ``section`` (empty if the POU has none)."""
        return next((v for s, v in self.sections if s == section), ())


def check_names(names, where: str) -> None:
    """Refuse names that are no ST identifier, a keyword, or equal ignoring case."""
    seen: dict[str, str] = {}
    for name in names:
        if not _IDENTIFIER.match(name) or name.upper() in RESERVED:
            raise ValueError(f"{where}: {name!r} is not a usable Structured Text identifier")
        key = name.upper()
        if key in seen:
            raise ValueError(f"{where}: {seen[key]!r} and {name!r} are the same name in "
                             "Structured Text (identifiers ignore case)")
        seen[key] = name


def comment(text: str) -> str:
    """``text`` as an ST comment body: ``(*`` and ``*)`` inside it are broken up."""
    return " ".join(text.replace("(*", "( *").replace("*)", "* )").split())


def declaration(variable: Variable) -> str:
    """``  name : TYPE := initial;  (* doc *)``."""
    text = f"  {variable.name} : {variable.type}"
    if variable.initial is not None:
        text += f" := {variable.initial}"
    text += ";"
    if variable.doc:
        text += f"  (* {comment(variable.doc)} *)"
    return text


def st_text(pou: Pou) -> str:
    """The POU as a Structured Text source file."""
    header = textwrap.wrap(comment(pou.comment), 94, break_on_hyphens=False,
                           break_long_words=False)
    lines = [f"{pou.kind} {pou.name}", f"(* {header[0]}", *(f"   {t}" for t in header[1:])]
    lines[-1] += " *)"
    for section, variables in pou.sections:
        if variables:
            lines += [section, *map(declaration, variables), "END_VAR"]
    lines += [*pou.body, f"END_{pou.kind}", ""]
    return "\n".join(lines)
