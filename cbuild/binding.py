"""Generated C as a shared library, called from Python through ctypes.

The pipeline of a folder written by ``codegen`` (``generated_c/double``,
``generated_c/float`` or any folder from :func:`codegen.emit.generate`)::

    lib = load_library("double")               # check manifest, gcc, dlopen
    step = lib.function("controller_step")      # one CasADi function
    u, state_next, *estimates = step(meas, ref, state, gains, modes)
    ctl = lib.controller(x_p0=0.1)              # the PLC wrapper hydrosmc_step
    out = ctl.step(meas, ref, modes)            # dict of outputs, status word

* The manifest is checked first: a folder whose hashes do not match the
  current sources is refused with :class:`StaleCodeError` ("run make codegen").
* the build goes through :mod:`cbuild.compiler` (strict flags, checked exit
  status, :class:`~cbuild.compiler.CompileError` with the compiler's message,
  an atomic build folder named by a digest of the sources and flags).
* Work arrays are sized once from the manifest's work sizes (CasADi's, an
  upper bound of the header's ``*_SZ_*``; the units carry no metadata
  functions) and reused for every call; every pointer argument is passed (the
  units have no NULL checks); every ctypes function has argtypes and restype set.
"""
from __future__ import annotations

import ctypes
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.manifest import REPO_ROOT, read_manifest
from codegen.project import FILE_LIST, check_project, default_out_dir, regenerate_command
from codegen.wrapper import controller_layout, struct_layouts

from .compiler import (
    CC,
    FLOAT_FLAGS,
    GENERATED_FLAGS,
    STRICT_FLAGS,
    WRAPPER_SOURCE,
    CompileError,
    Unit,
    build_once,
    compile_units,
    content_digest,
    link_shared,
    unit_flags,
)

LOG = logging.getLogger(__name__)

BUILD_ROOT = REPO_ROOT / "build" / "clib"

__all__ = ["CC", "FLOAT_FLAGS", "GENERATED_FLAGS", "STRICT_FLAGS", "CompileError", "CFunction",
           "Controller", "GeneratedLibrary", "StaleCodeError", "build_library", "ensure_fresh",
           "load_library", "plc_sources", "stack_usage", "unit_flags"]


class StaleCodeError(RuntimeError):
    """Generated C does not match the current sources."""


def ensure_fresh(source_dir: Path) -> dict:
    """The manifest of ``source_dir``; :class:`StaleCodeError` if it is stale."""
    problems = check_project(source_dir)
    if problems:
        raise StaleCodeError(
            f"{source_dir} does not match the current sources, run "
            f"`{regenerate_command(source_dir)}`:\n  " + "\n  ".join(problems))
    return read_manifest(source_dir)


def plc_sources(source_dir: Path) -> list[Path]:
    """The ``.c`` files a PLC project compiles, from the folder's ``FILES`` list."""
    names = (Path(source_dir) / FILE_LIST).read_text(encoding="utf-8").split()
    return [Path(source_dir) / name for name in names if name.endswith(".c")]


def build_library(source_dir: Path, build_dir: Path | None = None, allow_stale: bool = False,
                  extra_flags: tuple[str, ...] = (), units: tuple[str, ...] | None = None) -> Path:
    """Compile every ``.c`` of ``source_dir`` (or only ``units``) into one shared library, once.

    The library's folder name carries a digest of the sources and the flags,
    so a library built from other sources is never reused.

    Parameters
    ----------
    source_dir : path
        Folder with generated C and ``manifest.json``.
    build_dir : path, optional
        Where objects and the library go (default ``build/clib``).
    allow_stale : bool
        Build even if the manifest does not match the sources (tests of
        staleness itself; never for results).
    extra_flags : tuple of str
        Appended to every compile (e.g. sanitizers).
    units : tuple of str, optional
        Names of the ``.c`` files to compile (default: all). A build for one
        purpose (the sanitized fuzz of the wrapper) need not compile units it
        never calls; their symbols are then absent from the library.

    Returns
    -------
    Path
        The shared library.
    """
    source_dir = Path(source_dir)
    manifest = read_manifest(source_dir) if allow_stale else ensure_fresh(source_dir)
    precision = manifest["precision"]
    sources = sorted(path for path in source_dir.iterdir() if path.is_file()
                     and (units is None or path.suffix != ".c" or path.name in units))
    missing = sorted(set(units or ()) - {path.name for path in sources})
    if missing:
        raise FileNotFoundError(f"{source_dir} has no {', '.join(missing)}")
    digest = content_digest(((path.name, path.read_bytes()) for path in sources),
                            (*STRICT_FLAGS, *GENERATED_FLAGS, *FLOAT_FLAGS, *extra_flags))
    build_dir = Path(build_dir) if build_dir is not None else BUILD_ROOT
    library_name = f"lib{source_dir.name}.so"

    def populate(scratch: Path) -> None:
        units = [Unit(source, (*unit_flags(source, precision), *extra_flags), (source_dir,))
                 for source in sources if source.suffix == ".c"]
        link_shared(compile_units(units, scratch), scratch / library_name, extra_flags)

    folder = build_once(build_dir / f"{source_dir.name}-{digest[:16]}", populate)
    return folder / library_name


#: ``casadi_int`` and the integers of the generated interface (codegen.plcshape.INT_TYPE).
_CASADI_INT = ctypes.c_int32


class CFunction:
    """One generated CasADi function, called with numpy arrays.

    Inputs are dense arrays of the function's shapes (column-major flattening,
    as CasADi); outputs are new float64 arrays, ``(rows,)`` for column vectors.
    """

    def __init__(self, library: ctypes.CDLL, name: str, record: dict, real):
        self.name, self.symbol, self.real = name, record["symbol"], real
        for io in (*record["inputs"], *record["outputs"]):
            rows, cols = io["shape"]
            if io["nnz"] != rows * cols:
                raise ValueError(f"{name}.{io['name']} is sparse; only dense I/O is supported")
        self.inputs = [(io["name"], tuple(io["shape"])) for io in record["inputs"]]
        self.outputs = [(io["name"], tuple(io["shape"])) for io in record["outputs"]]
        real_p = ctypes.POINTER(real)
        self._eval = getattr(library, self.symbol)
        self._eval.argtypes = [ctypes.POINTER(real_p), ctypes.POINTER(real_p),
                               ctypes.POINTER(_CASADI_INT), real_p, _CASADI_INT]
        self._eval.restype = _CASADI_INT
        sz_arg, sz_res, sz_iw, sz_w = (int(record[k]) for k in ("sz_arg", "sz_res", "sz_iw",
                                                                 "sz_w"))
        dtype = np.float32 if real is ctypes.c_float else np.float64
        self._in = [np.zeros(int(np.prod(shape)), dtype) for _, shape in self.inputs]
        self._out = [np.zeros(int(np.prod(shape)), dtype) for _, shape in self.outputs]
        self._iw = (_CASADI_INT * max(sz_iw, 1))()
        self._w = (real * max(sz_w, 1))()
        self._arg = (real_p * max(sz_arg, 1))(*[b.ctypes.data_as(real_p) for b in self._in])
        self._res = (real_p * max(sz_res, 1))(*[b.ctypes.data_as(real_p) for b in self._out])

    def __call__(self, *args):
        """Evaluate once; returns a tuple of float64 arrays (one per output)."""
        if len(args) != len(self.inputs):
            raise TypeError(f"{self.name} takes {len(self.inputs)} inputs "
                            f"{[n for n, _ in self.inputs]}, got {len(args)}")
        for buffer, value, (name, shape) in zip(self._in, args, self.inputs, strict=True):
            value = np.asarray(value, dtype=np.float64)
            if value.size != buffer.size:
                raise ValueError(f"{self.name}.{name}: expected {shape}, got {value.shape}")
            buffer[:] = value.reshape(-1, order="F")
        status = self._eval(self._arg, self._res, self._iw, self._w, 0)
        if status != 0:
            raise RuntimeError(f"{self.symbol} returned {status}")
        return tuple(np.array(b, dtype=np.float64).reshape(s[0]) if s[1] == 1
                     else np.array(b, dtype=np.float64).reshape(s, order="F")
                     for b, (_, s) in zip(self._out, self.outputs, strict=True))

    def evaluate_many(self, *columns):
        """Evaluate on N inputs: each argument is (N, numel_i); returns (N, numel_o) arrays."""
        count = len(columns[0])
        results = [np.empty((count, int(np.prod(s)))) for _, s in self.outputs]
        for k in range(count):
            for result, value in zip(results, self(*(c[k] for c in columns)), strict=True):
                result[k] = np.asarray(value).reshape(-1, order="F")
        return results


def _structure(name: str, layout, real) -> type:
    kinds = {"real": real, "int": ctypes.c_int32, "uint32": ctypes.c_uint32}
    return type(name, (ctypes.Structure,), {"_fields_": [(n, kinds[k]) for n, k in layout]})


class Controller:
    """One ``hydrosmc_controller`` of the PLC wrapper, stepped from Python."""

    def __init__(self, library: "GeneratedLibrary", gains=None, x_p0: float = 0.0):
        self._lib, types = library, library.wrapper_types
        self._ctl = types["controller"]()
        self._input, self._output = types["input"](), types["output"]()
        params = None
        if gains is not None:
            params = self._params_struct(gains)
        status = library.wrapper.hydrosmc_init(ctypes.byref(self._ctl),
                                               None if params is None else ctypes.byref(params),
                                               x_p0)
        if status != 0:
            raise RuntimeError(f"hydrosmc_init returned {status}")
        self.cycle = 0          #: the cycle counter the next step sends unless given one

    @property
    def memory(self):
        """The ``hydrosmc_controller`` struct itself (ctypes; its bookkeeping fields by name)."""
        return self._ctl

    def _params_struct(self, gains):
        params = self._lib.wrapper_types["params"]()
        names = [n for n, _ in params._fields_]
        gains = np.asarray(gains, dtype=float)
        if gains.shape != (len(names),):
            raise ValueError(f"gains must have shape ({len(names)},), got {gains.shape}")
        for name, value in zip(names, gains, strict=True):
            setattr(params, name, float(value))
        return params

    def set_params(self, gains) -> None:
        """Replace the run-time parameters (order of ``hydrosmc_params``)."""
        status = self._lib.wrapper.hydrosmc_set_params(ctypes.byref(self._ctl),
                                                       ctypes.byref(self._params_struct(gains)))
        if status != 0:
            raise RuntimeError(f"hydrosmc_set_params returned {status}")

    @property
    def params(self) -> np.ndarray:
        """Active run-time parameters, in the order of ``hydrosmc_params``."""
        p = self._ctl.params
        return np.array([getattr(p, n) for n, _ in p._fields_])

    @property
    def state(self) -> np.ndarray:
        """Controller memory, in the order of ``hydrosmc_state``."""
        s = self._ctl.state
        return np.array([getattr(s, n) for n, _ in s._fields_])

    def step(self, meas, ref, modes, cycle: int | None = None) -> tuple[int, dict]:
        """One ``hydrosmc_step``; returns (return code, outputs incl. ``enable``, ``status``).

        ``cycle`` is the PLC's cycle counter (default: one more than the last
        step's, i.e. no missed cycle).
        """
        fields = [n for n, kind in self._input._fields_]
        readings = (*meas, *ref)
        for name, value in zip(fields[:len(readings)], readings, strict=True):
            setattr(self._input, name, float(value))
        flags = [n for n in fields[len(readings):] if n != "cycle"]
        for name, value in zip(flags, modes, strict=True):
            setattr(self._input, name, int(value))
        self.cycle = (self.cycle + 1 if cycle is None else int(cycle)) % (1 << 32)
        self._input.cycle = self.cycle
        code = self._lib.wrapper.hydrosmc_step(ctypes.byref(self._ctl), ctypes.byref(self._input),
                                               ctypes.byref(self._output))
        return code, {n: getattr(self._output, n) for n, _ in self._output._fields_}


@dataclass
class GeneratedLibrary:
    """A loaded shared library built from one generated folder."""

    path: Path
    source_dir: Path
    manifest: dict
    cdll: ctypes.CDLL

    @property
    def precision(self) -> str:
        return self.manifest["precision"]

    @property
    def real(self):
        """ctypes type of ``casadi_real`` in this build."""
        return ctypes.c_float if self.precision == "float" else ctypes.c_double

    def function_names(self) -> list[str]:
        return sorted(self.manifest["functions"])

    def function(self, name: str) -> CFunction:
        """The generated function ``name`` (the design's name, without prefix)."""
        if name not in self.manifest["functions"]:
            raise KeyError(f"{name} is not generated in {self.source_dir}; "
                           f"available: {self.function_names()}")
        return CFunction(self.cdll, name, self.manifest["functions"][name], self.real)

    @property
    def wrapper_types(self) -> dict:
        """ctypes Structures of ``hydrosmc.h`` for this precision."""
        if not hasattr(self, "_types"):
            step = self.manifest["functions"]["controller_step"]
            layouts = struct_layouts([o["name"] for o in step["outputs"]])
            types = {k: _structure(f"hydrosmc_{k}", getattr(layouts, k), self.real)
                     for k in ("input", "params", "state", "output")}
            kinds = {"params": types["params"], "state": types["state"],
                     "uint32": ctypes.c_uint32, "real": self.real}
            types["controller"] = type("hydrosmc_controller", (ctypes.Structure,), {
                "_fields_": [(name, kinds[kind]) for name, kind in controller_layout()]})
            self._types = types
        return self._types

    @property
    def wrapper(self) -> ctypes.CDLL:
        """The library with argtypes/restype of ``hydrosmc_init/set_params/step`` set."""
        if not (self.source_dir / WRAPPER_SOURCE).is_file():
            raise KeyError(f"{self.source_dir} has no {WRAPPER_SOURCE}")
        t = self.wrapper_types
        lib = self.cdll
        lib.hydrosmc_init.argtypes = [ctypes.POINTER(t["controller"]),
                                      ctypes.POINTER(t["params"]), self.real]
        lib.hydrosmc_set_params.argtypes = [ctypes.POINTER(t["controller"]),
                                            ctypes.POINTER(t["params"])]
        lib.hydrosmc_step.argtypes = [ctypes.POINTER(t["controller"]), ctypes.POINTER(t["input"]),
                                      ctypes.POINTER(t["output"])]
        lib.hydrosmc_default_params.argtypes = [ctypes.POINTER(t["params"])]
        for name in ("hydrosmc_init", "hydrosmc_set_params", "hydrosmc_step"):
            getattr(lib, name).restype = ctypes.c_int32
        lib.hydrosmc_default_params.restype = None
        return lib

    def controller(self, gains=None, x_p0: float = 0.0) -> Controller:
        """A new wrapper controller; ``gains`` None = the compiled-in defaults."""
        return Controller(self, gains, x_p0)


def load_library(source: str | Path = "double", build_dir: Path | None = None,
                 allow_stale: bool = False, extra_flags: tuple[str, ...] = (),
                 units: tuple[str, ...] | None = None) -> GeneratedLibrary:
    """Check, build (once) and load a generated folder.

    Parameters
    ----------
    source : "double", "float" or path
        ``generated_c/<precision>`` or any folder with a manifest.
    build_dir, allow_stale, extra_flags, units
        See :func:`build_library`.

    Raises
    ------
    StaleCodeError
        If the folder does not match the current sources (run ``make codegen``).
    CompileError
        If gcc fails (its message is included).
    """
    source_dir = default_out_dir(source) if source in ("double", "float") else Path(source)
    library = build_library(source_dir, build_dir, allow_stale, extra_flags, units)
    return GeneratedLibrary(path=library, source_dir=source_dir,
                            manifest=read_manifest(source_dir), cdll=ctypes.CDLL(str(library)))


def stack_usage(library: GeneratedLibrary) -> list[tuple[str, int, str]]:
    """(function location, bytes, kind) from the ``.su`` files of a build made
    with ``extra_flags=("-fstack-usage",)``, largest first."""
    rows = []
    for su in sorted(library.path.parent.glob("*.su")):
        for line in su.read_text().splitlines():
            location, size, kind = line.rsplit("\t", 2)
            rows.append((location.split(":")[0] + ":" + location.rsplit(":", 1)[-1],
                         int(size), kind))
    return sorted(rows, key=lambda row: -row[1])


def main(argv: list[str] | None = None) -> int:
    """``python -m cbuild.binding [double|float]``: build and print the stack use per function."""
    import argparse
    parser = argparse.ArgumentParser(prog="python -m cbuild.binding", description=main.__doc__)
    parser.add_argument("precision", nargs="?", default="double", choices=("double", "float"))
    parser.add_argument("--top", type=int, default=10, help="rows to print")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    library = load_library(args.precision, extra_flags=("-fstack-usage",))
    for location, size, kind in stack_usage(library)[:args.top]:
        print(f"{size:6d} B  {kind:8s} {location}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
