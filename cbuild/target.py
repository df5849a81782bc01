"""The PLC units on a Cortex-M, run on qemu: cross builds, replays, footprint, symbols.

A recorded input sequence goes through ``hydrosmc_step`` by the program
``target_files/replay.c.in`` (rendered from the wrapper's struct layouts),
built twice from the same sources by :func:`build_replay`:

* for a board of :data:`BOARDS` with ``arm-none-eabi-gcc`` and newlib
  (semihosting: the program reads and writes the host's files through qemu),
  linked with ``target_files/mps2.ld`` and ``startup.c``, and run by
  :func:`run_replay` on ``qemu-system-arm`` (``-icount shift=7``: SysTick
  counts instructions, :data:`TICKS_PER_INSTRUCTION`; the stack below the loop
  is painted and scanned);
* for the host (``board=None``, gcc), the reference the target must equal
  bit for bit.

Every compile goes through :mod:`cbuild.compiler` (the cross compiler is a
:class:`~cbuild.compiler.Unit`'s ``compiler``); the PLC units get the
generated files' flags (:func:`~cbuild.compiler.unit_flags`) plus the
board's and any ``extra_flags`` (later flags win: ``-std=gnu11``, ``-O3``).
:func:`footprint` links the smallest program with one controller against
the same program without, for the flash and RAM the PLC units cost.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from string import Template

import numpy as np

from codegen.manifest import read_manifest
from codegen.wrapper import controller_layout, struct_layouts

from .binding import plc_sources
from .compiler import (
    CC,
    Unit,
    build_once,
    compile_units,
    content_digest,
    link_executable,
    unit_flags,
)

FILES = Path(__file__).with_name("target_files")
CROSS = "arm-none-eabi-"
QEMU = "qemu-system-arm"
#: Debian packages that provide the tools (`.ci/run` installs them).
PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm")
#: Every instruction advances qemu's virtual clock by 2^ICOUNT_SHIFT ns.
ICOUNT_SHIFT = 7
#: SysTick on the processor clock of qemu's mps2 boards: 25 MHz.
TICK_NS = 40.0
TICKS_PER_INSTRUCTION = 2.0 ** ICOUNT_SHIFT / TICK_NS
#: Build flags of the replay program and start-up (GNU C for the asm).
PROGRAM_FLAGS = ("-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror")
#: Per-function sections (the link drops what is not called), frames, call graph.
PLC_FLAGS = ("-ffunction-sections", "-fdata-sections", "-fstack-usage", "-fcallgraph-info=su")
#: Fused multiply-add instructions of each instruction set (not vmla/vmls,
#: which round like a multiply and an add).
FUSED = re.compile(r"\b(vfma|vfms|vfnma|vfnms|vfmadd|vfmsub|vfnmadd|vfnmsub)\w*")


@dataclass(frozen=True)
class Board:
    """A Cortex-M configuration qemu emulates."""

    name: str                   #: key of out/bench.json's "target"
    machine: str                #: qemu -M
    cpu_flags: tuple[str, ...]  #: arm-none-eabi-gcc machine flags


BOARDS = {
    "cortex-m4f": Board("cortex-m4f", "mps2-an386",
                        ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")),
    "cortex-m7": Board("cortex-m7", "mps2-an500",
                       ("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16")),
}


def tool(name: str) -> str:
    """``arm-none-eabi-<name>``."""
    return CROSS + name


def missing_tools() -> list[str]:
    """Names of the tools (or newlib's semihosting specs) that are not installed."""
    missing = [name for name in (tool("gcc"), tool("nm"), tool("size"), tool("objdump"), QEMU)
               if shutil.which(name) is None]
    if not missing:
        specs = subprocess.run([tool("gcc"), "-print-file-name=rdimon.specs"],
                               capture_output=True, text=True, check=False).stdout.strip()
        if not Path(specs).is_file():
            missing.append("rdimon.specs (libnewlib-arm-none-eabi)")
    return missing


def install_hint() -> str:
    """What to install, for skip messages."""
    return ("apt-get install --no-install-recommends " + " ".join(PACKAGES)
            + f" (missing: {', '.join(missing_tools())})")


# ------------------------------------------------------------------ replay
def _reals_and_flags(manifest: dict):
    layouts = struct_layouts([o["name"] for o in manifest["functions"]["controller_step"]
                              ["outputs"]])
    reals = [n for n, kind in layouts.input if kind == "real"]
    flags = [n for n, kind in layouts.input if kind == "int"]
    return layouts, reals, flags


def record_fields(manifest: dict) -> list[tuple[str, str]]:
    """(name, kind) of everything one step writes, after its return code:
    the outputs, then the controller's memory and bookkeeping (not params)."""
    layouts, _, _ = _reals_and_flags(manifest)
    fields = list(layouts.output)
    for name, kind in controller_layout():
        if kind == "state":
            fields += [(f"state.{n}", k) for n, k in layouts.state]
        elif kind != "params":
            fields.append((name, kind))
    return fields


def record_dtype(manifest: dict) -> np.dtype:
    """numpy dtype of one step of a replay's OUTPUTS file."""
    real = "<f4" if manifest["precision"] == "float" else "<f8"
    kinds = {"real": real, "uint32": "<u4", "int": "<i4"}
    return np.dtype([("code", "<i4")] + [(n, kinds[k]) for n, k in record_fields(manifest)])


def render_replay(manifest: dict) -> str:
    """Source of the replay program for a generated folder's manifest."""
    _, reals, flags = _reals_and_flags(manifest)
    read = [f"    inputs[k].{n} = (hydrosmc_real) r[{i}];" for i, n in enumerate(reals)]
    read += [f"    inputs[k].{n} = (int32_t) (raw[{1 + i}] > 0.5);" for i, n in enumerate(flags)]
    read += [f"    inputs[k].{n} = (uint32_t) k;" for n, kind in _reals_and_flags(manifest)[0].input
             if kind == "uint32"]      # the cycle counter: one row per cycle
    writers = {"real": "put_real", "uint32": "put_u32", "int": "put_i32"}
    write = []
    for name, kind in record_fields(manifest):
        source = "memory[k]." + name if name.startswith("state.") or name in dict(
            controller_layout()) else "outputs[k]." + name
        write.append(f"    {writers[kind]}(f, {source});")
    return Template((FILES / "replay.c.in").read_text(encoding="utf-8")).substitute(
        n_flags=len(flags), n_reals=len(reals), input_names=", ".join(reals),
        record_text=", ".join(n for n, _ in record_fields(manifest)),
        read_inputs="\n".join(read), write_record="\n".join(write))


def write_inputs(path: Path, rows: np.ndarray, modes) -> Path:
    """A replay's INPUTS file: rows (n, len(input reals)) and the mode flags."""
    rows = np.asarray(rows, dtype=float)
    data = np.concatenate([[len(rows)], np.asarray(modes, dtype=float), rows.ravel()])
    data.astype("<f8").tofile(path)
    return Path(path)


@dataclass(frozen=True)
class ReplayBuild:
    """The replay program of one generated folder for one board (None: host)."""

    board: Board | None
    precision: str
    executable: Path
    objects: dict[str, Path]     #: PLC unit file name -> object
    manifest: dict


def build_replay(source_dir: Path, board: Board | None, build_root: Path,
                 extra_flags: tuple[str, ...] = ()) -> ReplayBuild:
    """Compile the PLC units of ``source_dir`` and the replay program, once."""
    source_dir = Path(source_dir)
    manifest = read_manifest(source_dir)
    precision = manifest["precision"]
    compiler = tool("gcc") if board is not None else CC
    cpu = board.cpu_flags if board is not None else ()
    target = ("-DTARGET",) if board is not None else ()
    units = [Unit(source, (*cpu, *unit_flags(source, precision), *PLC_FLAGS, *extra_flags),
                  (source_dir,), compiler) for source in plc_sources(source_dir)]
    replay_text = render_replay(manifest)
    link = (*cpu, "--specs=rdimon.specs", "-nostartfiles", "-T", str(FILES / "mps2.ld"),
            "-Wl,--gc-sections") if board is not None else ()
    # the headers too: a header-only change (a macro of hydrosmc.h) is another build
    digest = content_digest(
        [*((u.source.name, u.source.read_bytes()) for u in units),
         *((h.name, h.read_bytes()) for h in sorted(source_dir.glob("*.h"))),
         ("replay.c", replay_text.encode()),
         *((p.name, p.read_bytes()) for p in sorted(FILES.iterdir()))],
        (*(f for u in units for f in u.flags), *target, *link), compiler)
    name = board.name if board is not None else "host"

    def populate(scratch: Path) -> None:
        (scratch / "replay.c").write_text(replay_text, encoding="utf-8")
        programs = [Unit(scratch / "replay.c", (*cpu, *PROGRAM_FLAGS, *target), (source_dir,),
                         compiler)]
        if board is not None:
            programs.append(Unit(FILES / "startup.c", (*cpu, *PROGRAM_FLAGS, "-DSEMIHOSTING"), (),
                                 compiler))
        objects = compile_units([*units, *programs], scratch, position_independent=False)
        link_executable(objects, scratch / "replay.elf", link, compiler)

    folder = build_once(Path(build_root) / f"replay-{name}-{precision}-{digest[:16]}", populate)
    return ReplayBuild(board, precision, folder / "replay.elf",
                       {u.source.name: folder / (u.source.stem + ".o") for u in units}, manifest)


@dataclass(frozen=True)
class Replay:
    """What one run of the replay program wrote."""

    records: np.ndarray            #: one row per step, dtype :func:`record_dtype`
    ticks: np.ndarray | None       #: SysTick ticks per step (target only)
    stack_bytes: int | None        #: painted stack below the loop's SP (target only)

    def instructions(self) -> np.ndarray:
        """Instructions per step (target only)."""
        if self.ticks is None:
            raise ValueError("instruction counts exist for target runs only")
        return self.ticks / TICKS_PER_INSTRUCTION


_SUMMARY = re.compile(r"replay steps=(\d+) calibration_ticks_per_1000_nops=(\d+) "
                      r"empty_ticks=(\d+) stack_bytes=(\d+)")


def run_replay(build: ReplayBuild, inputs: Path, work_dir: Path, timeout: float = 300.0) -> Replay:
    """Run the replay of ``build`` on ``inputs``; files go to ``work_dir``."""
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    name = build.board.name if build.board is not None else "host"
    outputs, counts = f"{name}-{build.precision}.out", f"{name}-{build.precision}.ticks"
    shutil.copyfile(inputs, work_dir / "inputs.bin")
    if build.board is None:
        command = [str(build.executable), "inputs.bin", outputs]
    else:
        # paths relative to work_dir: semihosting opens them from qemu's cwd
        command = [QEMU, "-M", build.board.machine, "-nographic", "-monitor", "none", "-serial",
                   "none", "-icount", f"shift={ICOUNT_SHIFT}", "-semihosting-config",
                   f"enable=on,target=native,arg=replay,arg=inputs.bin,arg={outputs},"
                   f"arg={counts}", "-kernel", str(build.executable)]
    done = subprocess.run(command, cwd=work_dir, capture_output=True, text=True, timeout=timeout,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited with {done.returncode}:\n"
                           f"{done.stdout}{done.stderr}")
    records = np.fromfile(work_dir / outputs, record_dtype(build.manifest))
    if build.board is None:
        return Replay(records, None, None)
    summary = _SUMMARY.search(done.stdout)
    if summary is None or int(summary.group(1)) != len(records):
        raise RuntimeError(f"replay on {name} printed no summary:\n{done.stdout}")
    calibration = int(summary.group(2)) / 1000.0
    if abs(calibration - TICKS_PER_INSTRUCTION) > 0.01:
        raise RuntimeError(f"qemu's clock: {calibration} ticks per nop, expected "
                           f"{TICKS_PER_INSTRUCTION} (icount shift {ICOUNT_SHIFT}, 25 MHz)")
    ticks = np.fromfile(work_dir / counts, "<u4").astype(float)
    return Replay(records, ticks, int(summary.group(4)))


def differing_steps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Indices of the steps whose records differ in any bit."""
    if a.dtype != b.dtype or len(a) != len(b):
        raise ValueError("records of different builds or lengths")
    width = a.dtype.itemsize
    return np.nonzero((a.view(np.uint8).reshape(len(a), width)
                       != b.view(np.uint8).reshape(len(b), width)).any(axis=1))[0]


# --------------------------------------------------------- objects, image
def _run(command: list[str]) -> str:
    return subprocess.run(command, capture_output=True, text=True, check=True).stdout


def object_symbols(objects: dict[str, Path], board: Board | None) -> dict:
    """Per object: ``text``/``data``/``bss`` bytes (size), ``writable`` data
    symbols (nm types b, B, d, D) and ``undefined`` symbols."""
    nm, size = (tool("nm"), tool("size")) if board is not None else ("nm", "size")
    report = {}
    for name, path in objects.items():
        text, data, bss = (int(v) for v in _run([size, str(path)]).splitlines()[1].split()[:3])
        symbols = [line.split() for line in _run([nm, str(path)]).splitlines() if line.strip()]
        report[name] = {"text": text, "data": data, "bss": bss,
                        "writable": sorted(s[-1] for s in symbols if s[-2] in "bBdD"),
                        "undefined": sorted(s[-1] for s in symbols if s[-2] == "U")}
    return report


def fused_operations(objects: dict[str, Path], board: Board | None) -> int:
    """Fused multiply-add instructions in the objects' code."""
    objdump = tool("objdump") if board is not None else "objdump"
    return sum(len(FUSED.findall(_run([objdump, "-d", str(p)]))) for p in objects.values())


def footprint(source_dir: Path, board: Board, build_root: Path,
              extra_flags: tuple[str, ...] = ()) -> dict:
    """Flash and RAM [bytes] the PLC units add to the smallest program.

    Links ``target_files/footprint.c`` (one static controller stepped in a
    loop, newlib's ``nosys.specs``, ``--gc-sections``) with and without the
    controller; flash = text + data (the initial values), RAM = data + bss.
    The controller object is in the RAM (``controller_bytes``, its size;
    the image difference rounds to the 8-byte alignment of ``.bss``); so is
    whatever libc data the units pull in (newlib's errno block unless
    ``-fno-math-errno``).
    """
    source_dir = Path(source_dir)
    precision = read_manifest(source_dir)["precision"]
    compiler = tool("gcc")
    units = [Unit(s, (*board.cpu_flags, *unit_flags(s, precision), *PLC_FLAGS, *extra_flags),
                  (source_dir,), compiler) for s in plc_sources(source_dir)]
    link = (*board.cpu_flags, "--specs=nosys.specs", "-nostartfiles", "-T",
            str(FILES / "mps2.ld"), "-Wl,--gc-sections")
    digest = content_digest([*((u.source.name, u.source.read_bytes()) for u in units),
                             *((p.name, p.read_bytes()) for p in sorted(FILES.iterdir()))],
                            (*(f for u in units for f in u.flags), *link), compiler)

    def populate(scratch: Path) -> None:
        plc = compile_units(units, scratch, position_independent=False)
        for variant, define in (("with", ("-DWITH_CONTROLLER",)), ("without", ())):
            (scratch / variant).mkdir()
            programs = compile_units(
                [Unit(FILES / "footprint.c", (*board.cpu_flags, *PROGRAM_FLAGS, *define,
                                              "-ffunction-sections", "-fdata-sections"),
                      (source_dir,), compiler),
                 Unit(FILES / "startup.c", (*board.cpu_flags, *PROGRAM_FLAGS), (), compiler)],
                scratch / variant, position_independent=False)
            link_executable([*programs, *(plc if variant == "with" else [])],
                            scratch / f"{variant}.elf", link, compiler)

    folder = build_once(Path(build_root) / f"footprint-{board.name}-{precision}-{digest[:16]}",
                        populate)
    sizes = {}
    for variant in ("with", "without"):
        line = _run([tool("size"), str(folder / f"{variant}.elf")]).splitlines()[1].split()
        sizes[variant] = [int(v) for v in line[:3]]
    (text, data, bss), (text0, data0, bss0) = sizes["with"], sizes["without"]
    objects = [line.split() for line in _run([tool("nm"), "-S", str(folder / "with.elf")])
               .splitlines()]
    controller = [int(f[1], 16) for f in objects if len(f) == 4 and f[3].startswith("ctl.")]
    return {"flash_bytes": (text + data) - (text0 + data0),
            "ram_bytes": (data + bss) - (data0 + bss0),
            "data_bytes": data - data0, "bss_bytes": bss - bss0,
            "controller_bytes": controller[0] if len(controller) == 1 else None}
