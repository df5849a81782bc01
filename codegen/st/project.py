"""The Structured Text export: the controller law as IEC 61131-3 function blocks.

``hydrosmc export st --out DIR`` writes, for one parameter file and precision:

* ``FB_HydrosmcLaw.st``: one controller sample, ``controller_step`` printed
  from its instruction list (:mod:`codegen.st.law`); inputs and outputs
  named as the C wrapper's struct fields (``codegen.wrapper.STEP_INPUTS``);
* ``FB_HydrosmcInitialState.st``: the controller memory for a piston at rest
  (``controller_initial_state``, the C wrapper's start-up and restart state);
* ``FB_Hydrosmc.st``: the PLC wrapper around both (:mod:`codegen.st.wrapper`):
  the guards, status word, drive enable, recovery and latching of
  ``hydrosmc.c``, the block a PLC program calls once per cycle;
* ``hydrosmc.xml``: all three as one PLCopen XML project (:mod:`codegen.st.plcopen`);
* ``manifest.json``: what it was made from (parameter file and its sha256,
  CasADi version, precision) and the sha256 of every file, so the folder is
  one codegen owns (:func:`codegen.writer.check_output_folder`).

Byte-identical on every run for the same inputs.
"""
from __future__ import annotations

import logging
from pathlib import Path

import casadi as ca

from design.controller import CONTROLLER_STATE_NAMES, MODE_NAMES
from design.instructions import instructions

from ..manifest import CASADI_VERSION, MANIFEST_NAME, build_manifest, relative_path, sha256_file
from ..project import checked_design, initial_state_function
from ..wrapper import (
    FIELD_DOCS,
    INIT_DOCS,
    STATE_OUTPUT,
    STEP_INPUTS,
    check_guard_names,
    check_step_signature,
    struct_layouts,
)
from ..writer import check_output_folder, write_tree_atomically
from .law import REAL_TYPES, function_block
from .plcopen import project_xml
from .pou import Pou, st_text
from .wrapper import INITIAL_STATE_BLOCK, LAW_BLOCK, WRAPPER_BLOCK, wrapper_block

LOG = logging.getLogger(__name__)

__all__ = ["INITIAL_STATE_BLOCK", "LAW_BLOCK", "WRAPPER_BLOCK", "render_st", "write_st"]
PLCOPEN_FILE = "hydrosmc.xml"
#: ST names of ``state_next``'s elements (``z0_next`` ...).
NEXT_STATE_NAMES = tuple(f"{name}_next" for name in CONTROLLER_STATE_NAMES)


def _doc(name: str) -> str | None:
    """FIELD_DOCS of a law variable (``z0_next``: the next value of ``z0``)."""
    base = name.removesuffix("_next")
    text = FIELD_DOCS.get(base)
    if text is None:
        return None
    if name in MODE_NAMES:          # BOOL in ST, an int32_t in C
        text = text.replace("nonzero:", "TRUE:", 1)
    return f"next value of {text}" if name != base else text


def law_blocks(step: ca.Function, initial_state: ca.Function, precision: str,
               source: str) -> tuple[Pou, Pou]:
    """(``FB_HydrosmcLaw``, ``FB_HydrosmcInitialState``) of the design functions.

    ``source`` (the parameter file and its sha256) goes into the header comments.
    """
    check_step_signature(step)
    names = {name: elements for name, (_, elements) in STEP_INPUTS.items()}
    names[STATE_OUTPUT] = NEXT_STATE_NAMES
    docs = {n: d for group in (*names.values(), step.name_out()) for n in group
            if (d := _doc(n)) is not None}
    law = function_block(
        instructions(step), LAW_BLOCK, precision, names, docs, flags=MODE_NAMES,
        comment=(f"One controller sample of hydrosmc ({source}): HOSM observer update, "
                 "friction compensation (21), force reference (16), inner loop (14), "
                 "linearizing law (11), saturation. Call once per sample time; feed the "
                 "state outputs back into the state inputs."))
    initial = function_block(
        instructions(initial_state), INITIAL_STATE_BLOCK, precision,
        {"state": CONTROLLER_STATE_NAMES},
        {**INIT_DOCS, **{n: FIELD_DOCS[n] for n in CONTROLLER_STATE_NAMES}},
        comment=(f"Controller memory for a piston at rest at x_p0 ({source}): the start-up "
                 "and restart state of the C wrapper."))
    return law, initial


def render_st(precision: str = "double", params_path: str | Path | None = None
              ) -> dict[str, bytes]:
    """Every file of the export in memory, ``{name: bytes}``, manifest included."""
    params_path, params, design = checked_design(precision, params_path)
    source = (f"{REAL_TYPES[precision]}, parameters {relative_path(params_path)} "
              f"sha256 {sha256_file(params_path)[:12]}")
    law, initial = law_blocks(design.controller_step, initial_state_function(params),
                              precision, source)
    check_guard_names()
    wrapper = wrapper_block(struct_layouts(design.controller_step.name_out()), params,
                            precision, source)
    pous = (law, initial, wrapper)
    files = {f"{pou.name}.st": st_text(pou).encode("utf-8") for pou in pous}
    files[PLCOPEN_FILE] = project_xml(pous, "hydrosmc",
                                      f"casadi {CASADI_VERSION}").encode("utf-8")
    files[MANIFEST_NAME] = build_manifest(precision, {"params": [params_path]}, files, {})
    return files


def write_st(out_dir: str | Path, precision: str = "double",
             params_path: str | Path | None = None) -> Path:
    """Write the export into ``out_dir`` (a folder codegen owns), atomically."""
    out_dir = check_output_folder(out_dir)
    files = render_st(precision, params_path)
    write_tree_atomically(files, out_dir)
    LOG.info("wrote %s", ", ".join(sorted(files)))
    return out_dir
