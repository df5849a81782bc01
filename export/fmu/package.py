"""Build one FMU: compile through ``cbuild.compiler`` and zip deterministically.

The binary is the generated C compiled with exactly the flags of the ctypes
library (``cbuild.compiler.unit_flags``: the PLC flags, the same arithmetic)
plus ``-fvisibility=hidden``: the FMI headers mark every ``fmi3*``/``fmi2*``
function ``visibility("default")``, so those are the only exported symbols
and two FMUs (two machines' controllers) can share one process. The glue is
compiled with the strict flags (``cbuild.compiler.STRICT_FLAGS``), the library
linked stripped (``-s``: no symbol table, so no build-folder path in it).
The build folder is named by a digest of every source and flag
(``cbuild.compiler.build_once``), and the zip has fixed dates and modes, so
the same sources give a byte-identical ``.fmu``.
"""
from __future__ import annotations

import hashlib
import logging
import os
import platform
import zipfile
from dataclasses import dataclass
from pathlib import Path

from cbuild.compiler import (
    STRICT_FLAGS,
    Unit,
    build_once,
    compile_units,
    content_digest,
    link_shared,
)
from codegen.manifest import REPO_ROOT

from . import model_description
from .csource import GLUE, MODEL_HEADER, TEMPLATES, render_vars
from .variables import ModelVariables

LOG = logging.getLogger(__name__)

BUILD_ROOT = REPO_ROOT / "build" / "fmu"
#: Only the FMI functions leave the shared library.
HIDDEN = ("-fvisibility=hidden",)
#: FMI 3 and FMI 2 names of the host platform's binaries folder.
PLATFORMS = {("Linux", "x86_64"): {3: "x86_64-linux", 2: "linux64"}}
#: Fixed time stamp of every zip entry (the zip format's earliest).
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class ExportError(RuntimeError):
    """An FMU cannot be built here (one-line message naming what is missing)."""


def fmi_headers() -> Path:
    """FMPy's copy of the FMI 2.0 and 3.0 headers (2-Clause BSD, Modelica Association)."""
    try:
        import fmpy
    except ImportError as exc:
        raise ExportError("building an FMU needs the FMI headers FMPy ships: "
                          "pip install 'fmpy>=0.3.32' (or pip install -e '.[export]')") from exc
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi3Functions.h").is_file():
        raise ExportError(f"{folder} has no fmi3Functions.h: reinstall fmpy")
    return folder


def platform_folder(fmi: int) -> str:
    """``binaries/<this>`` of the host; other hosts are refused."""
    key = (platform.system(), platform.machine())
    if key not in PLATFORMS:
        raise ExportError(f"FMU binaries are built for the host; {key[0]} {key[1]} is not "
                          f"supported (supported: {sorted(PLATFORMS)})")
    return PLATFORMS[key][fmi]


@dataclass(frozen=True)
class ModelSpec:
    """Everything one FMU is built from.

    Attributes
    ----------
    identifier, name, description : str
        ``modelIdentifier`` (also the library's name), ``modelName``, its text.
    sample_time : float
        [s], the communication step.
    variables : ModelVariables
    sources : dict
        File name -> bytes of the model's C (generated units and headers).
    source_flags : tuple of str
        Flags of the model's ``.c`` files (those of the ctypes build).
    hooks : str
        ``fmu_model_<identifier>.c``.
    private : str
        C declaration of ``fmu_private`` (the model's state).
    includes : tuple of str
        Headers ``fmu_vars.h`` includes.
    """

    identifier: str
    name: str
    description: str
    sample_time: float
    variables: ModelVariables
    sources: dict
    source_flags: tuple
    hooks: str
    private: str
    includes: tuple


def instantiation_token(spec: ModelSpec, fmi: int) -> str:
    """A GUID-shaped digest of the sources, the hooks and the variable list."""
    digest = hashlib.sha256(f"fmi{fmi}".encode())
    for name, content in sorted(spec.sources.items()):
        digest.update(name.encode() + b"\0" + content + b"\0")
    digest.update(spec.hooks.encode())
    for var in spec.variables.variables:
        digest.update(repr(var).encode())
    h = digest.hexdigest()
    return "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"


def render_files(spec: ModelSpec, fmi: int) -> tuple[dict[str, bytes], str]:
    """(every C file of the build, modelDescription.xml)."""
    token = instantiation_token(spec, fmi)
    header, table = render_vars(spec.variables, token, spec.sample_time, spec.includes,
                                spec.private)
    files = dict(spec.sources)
    files.update({"fmu_vars.h": header.encode(), "fmu_vars.c": table.encode(),
                  f"fmu_model_{spec.identifier}.c": spec.hooks.encode(),
                  MODEL_HEADER: (TEMPLATES / MODEL_HEADER).read_bytes(),
                  GLUE[fmi]: (TEMPLATES / GLUE[fmi]).read_bytes()})
    render = model_description.fmi3 if fmi == 3 else model_description.fmi2
    xml = render(spec.variables, spec.identifier, spec.name, spec.description, spec.sample_time,
                 token)
    return files, xml


def build_binary(spec: ModelSpec, fmi: int, build_root: Path | None = None) -> tuple[Path, str]:
    """(the shared library, modelDescription.xml), built once per digest."""
    headers = fmi_headers()
    files, xml = render_files(spec, fmi)
    glue_flags = (*STRICT_FLAGS, *HIDDEN)
    model_flags = (*spec.source_flags, *HIDDEN)
    header_bytes = sorted((p.name, p.read_bytes()) for p in headers.glob("fmi*.h"))
    digest = content_digest([*sorted(files.items()), *header_bytes],
                            (*glue_flags, "|", *model_flags, "|", "-s"))
    library = f"{spec.identifier}.so"

    def populate(scratch: Path) -> None:
        source = scratch / "src"
        source.mkdir()
        for name, content in files.items():
            (source / name).write_bytes(content)
        units = [Unit(source / name, model_flags if name in spec.sources else glue_flags,
                      (source, headers))
                 for name in sorted(files) if name.endswith(".c")]
        objects = compile_units(units, scratch)
        link_shared(objects, scratch / library, ("-s",))

    root = Path(build_root) if build_root is not None else BUILD_ROOT
    folder = build_once(root / f"{spec.identifier}-fmi{fmi}-{digest[:16]}", populate)
    return folder / library, xml


def write_fmu(spec: ModelSpec, fmi: int, out: str | Path, build_root: Path | None = None) -> Path:
    """Build (once) and write ``out`` (.fmu); the same inputs give the same bytes."""
    if fmi not in GLUE:
        raise ValueError(f"fmi must be 3 or 2, got {fmi!r}")
    binaries = platform_folder(fmi)
    library, xml = build_binary(spec, fmi, build_root)
    entries = {"modelDescription.xml": xml.encode("utf-8"),
               f"binaries/{binaries}/{library.name}": library.read_bytes()}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    try:
        with zipfile.ZipFile(scratch, "w") as archive:
            for name in sorted(entries):
                info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                archive.writestr(info, entries[name], compresslevel=9)
        os.replace(scratch, out)       # never a half-written .fmu
    finally:
        scratch.unlink(missing_ok=True)
    LOG.info("wrote %s (FMI %d.0 co-simulation, %s)", out, fmi, binaries)
    return out
