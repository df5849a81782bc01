"""A machine folder: where one machine's files live, and the writer that owns them.

``hydrosmc machine new DATASHEET --out DIR`` writes::

    DIR/datasheet.toml     copy of the datasheet it was made from
    DIR/params.toml        design parameters (schema of design/params/paper_bench.toml)
    DIR/truth_plant.toml   truth plant of the simulator (schema of sim/plant/truth_plant.toml)
    DIR/experiments.toml   the machine's experiments (sim.experiment_file)
    DIR/README.md          derived numbers: forces, speeds, natural frequencies, limits
    DIR/design.toml        designed gains and the loop's verdict (hydrosmc design)
    DIR/design.md          the gain design's report (hydrosmc design)
    DIR/design.png         its modes: damping against frequency (hydrosmc design)

and later commands add ``DIR/generated_c/{double,float}`` (``hydrosmc codegen
--machine DIR``) and ``DIR/out/`` (``hydrosmc sim/demo --machine DIR``).
Every stage finds a machine's files through :class:`MachineFolder`, so the
layout is written down once.

:func:`write_owned_files` replaces only the files ``machine new`` owns
(:data:`OWNED_FILES`), each atomically (a temporary file in the same folder,
fsync, rename); anything else in the folder (generated C, results, a user's
notes) is never touched.
"""
from __future__ import annotations

import logging
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

LOG = logging.getLogger(__name__)

DATASHEET_NAME = "datasheet.toml"
PARAMS_NAME = "params.toml"
TRUTH_NAME = "truth_plant.toml"
EXPERIMENTS_NAME = "experiments.toml"
README_NAME = "README.md"
DESIGN_NAME = "design.toml"
DESIGN_REPORT_NAME = "design.md"
DESIGN_PLOT_NAME = "design.png"
#: The files ``hydrosmc machine new`` writes and may replace with ``--force``
#: (``hydrosmc design`` the last three).
OWNED_FILES = (DATASHEET_NAME, PARAMS_NAME, TRUTH_NAME, EXPERIMENTS_NAME, README_NAME,
               DESIGN_NAME, DESIGN_REPORT_NAME, DESIGN_PLOT_NAME)
GENERATED_C_NAME = "generated_c"
OUT_NAME = "out"
#: Environment variable that points the derivation notebooks at a machine folder.
MACHINE_ENVIRONMENT = "HYDROSMC_MACHINE"


class MachineError(ValueError):
    """A path that is not a usable machine folder (one-line message)."""


@dataclass(frozen=True)
class MachineFolder:
    """The files of one machine folder (paths only; see the module docstring)."""

    root: Path

    @classmethod
    def open(cls, path: str | Path) -> "MachineFolder":
        """An existing machine folder; :class:`MachineError` if ``path`` is not one."""
        root = Path(path)
        if not root.is_dir():
            raise MachineError(f"{root}: no such machine folder (create one with "
                               f"`hydrosmc machine new DATASHEET.toml --out {root}`)")
        missing = [name for name in (PARAMS_NAME, TRUTH_NAME, EXPERIMENTS_NAME)
                   if not (root / name).is_file()]
        if missing:
            raise MachineError(f"{root}: not a machine folder, {', '.join(missing)} missing "
                               f"(create it with `hydrosmc machine new DATASHEET.toml --out "
                               f"{root}`)")
        return cls(root)

    @property
    def params(self) -> Path:
        return self.root / PARAMS_NAME

    @property
    def truth(self) -> Path:
        return self.root / TRUTH_NAME

    @property
    def experiments(self) -> Path:
        return self.root / EXPERIMENTS_NAME

    @property
    def datasheet(self) -> Path:
        return self.root / DATASHEET_NAME

    @property
    def readme(self) -> Path:
        return self.root / README_NAME

    @property
    def design(self) -> Path:
        return self.root / DESIGN_NAME

    @property
    def out(self) -> Path:
        return self.root / OUT_NAME

    def generated_c(self, precision: str = "double") -> Path:
        """``DIR/generated_c/<precision>``, the machine's controller C."""
        return self.root / GENERATED_C_NAME / precision

    @property
    def name(self) -> str:
        """The datasheet's ``name`` (the folder's name if the copy cannot be read)."""
        try:
            name = tomllib.loads(self.datasheet.read_text(encoding="utf-8")).get("name")
        except (OSError, ValueError):
            name = None
        return name if isinstance(name, str) and name else self.root.resolve().name


def notebook_machine() -> MachineFolder | None:
    """The machine folder the notebooks run on (``$HYDROSMC_MACHINE``), or None."""
    path = os.environ.get(MACHINE_ENVIRONMENT)
    return MachineFolder.open(path) if path else None


def notebook_params_file() -> Path | None:
    """The design parameter file the notebooks load: the machine's, or None (the paper's)."""
    machine = notebook_machine()
    return machine.params if machine is not None else None


def machine_of_generated(folder: str | Path) -> MachineFolder | None:
    """The machine folder whose ``generated_c/<precision>`` ``folder`` is, or None."""
    folder = Path(folder)
    root = folder.parent.parent
    if folder.parent.name == GENERATED_C_NAME and (root / PARAMS_NAME).is_file():
        return MachineFolder(root)
    return None


def _write_atomically(path: Path, content: bytes) -> None:
    temporary = path.parent / f".{path.name}.tmp-{os.getpid()}"
    try:
        with open(temporary, "wb") as stream:
            stream.write(content)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_owned_files(root: str | Path, files: Mapping[str, str | bytes],
                      force: bool = False) -> Path:
    """Write ``files`` (names of :data:`OWNED_FILES` -> text or bytes) into the folder ``root``.

    A missing folder is created; an empty one is used. A non-empty folder is
    refused unless ``force``, and even then only the owned files are replaced
    (everything else in it stays as it is).

    Raises
    ------
    MachineError
        ``root`` is a file, is not empty (without ``force``), or a name is not owned.
    """
    root = Path(root)
    foreign = sorted(set(files) - set(OWNED_FILES))
    if foreign:
        raise ValueError(f"machine new does not own {foreign}")
    if root.exists() and not root.is_dir():
        raise MachineError(f"{root}: exists and is not a folder")
    if root.is_dir() and any(root.iterdir()) and not force:
        raise MachineError(f"{root}: not empty; use --force to replace the files machine new "
                           f"writes ({', '.join(OWNED_FILES)}), nothing else is touched")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MachineError(f"{root}: cannot create it ({exc.strerror})") from exc
    for name in OWNED_FILES:
        if name in files:
            content = files[name]
            _write_atomically(root / name,
                              content if isinstance(content, bytes) else content.encode("utf-8"))
    LOG.info("wrote %s into %s", ", ".join(n for n in OWNED_FILES if n in files), root)
    return root
