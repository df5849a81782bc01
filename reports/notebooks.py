"""Execute the derivation notebooks and render them to HTML (``hydrosmc notebooks``).

The notebooks live in ``notebooks/`` as jupytext percent-format ``.py``
files (diffable). Each one is converted to a notebook, executed top to bottom
by nbclient in a fresh kernel, written to ``build/notebooks/NAME.ipynb`` and
rendered to ``build/notebooks/NAME.html`` next to it. A failing cell stops that
notebook; the command reports the notebook, the cell number and the line in
the ``.py`` source, still writes the partially executed ``.ipynb`` for
inspection, and exits non-zero.

With a machine folder (``hydrosmc notebooks --machine DIR``, ``make
notebooks MACHINE=DIR``) the kernel gets ``HYDROSMC_MACHINE=DIR`` and the
notebooks derive everything from that machine's parameters
(:func:`design.machine.notebook_params_file`); the HTML goes to
``DIR/out/notebooks``. The HTML renders its equations with a local MathJax
copied next to it (:mod:`reports.mathjax`): no CDN, readable offline.

The kernel is always *this* interpreter (``sys.executable`` with ipykernel),
whatever kernelspecs the user has installed elsewhere, so that a fresh
virtual environment executes the notebooks against its own packages.
"""
from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path

import design
from design.machine import MACHINE_ENVIRONMENT

from .mathjax import install_mathjax

log = logging.getLogger(__name__)

REPO_ROOT = Path(design.__file__).resolve().parent.parent
NOTEBOOK_DIR = REPO_ROOT / "notebooks"
DEFAULT_OUTPUT_DIR = Path("build") / "notebooks"
#: An empty script (a data URL: nothing is fetched).
NO_SCRIPT = "data:text/javascript,"
DEFAULT_CELL_TIMEOUT = 300.0  # s per cell; generous for a slow CI machine, never hit normally


class NotebookError(RuntimeError):
    """A notebook cell raised; the message names notebook, cell and source line."""

    def __init__(self, notebook: str, cell: int | None, line: int | None, detail: str):
        self.notebook, self.cell, self.line, self.detail = notebook, cell, line, detail
        self.notebook_node = None      #: the partially executed notebook, when there is one
        where = f"cell {cell}" if cell is not None else "a cell"
        if line is not None:
            where += f" (line {line} of {notebook})"
        super().__init__(f"notebook {notebook}: {where} failed: {detail}")


def notebook_sources(directory: Path = NOTEBOOK_DIR) -> list[Path]:
    """The notebooks ``NN_name.py`` in ``directory``, in order."""
    return sorted(p for p in directory.glob("[0-9][0-9]_*.py") if p.is_file())


def _kernel_manager():
    """A kernel manager that starts ipykernel under ``sys.executable``."""
    from jupyter_client.kernelspec import KernelSpec, KernelSpecManager
    from jupyter_client.manager import KernelManager

    class ThisInterpreterSpecs(KernelSpecManager):
        def get_kernel_spec(self, kernel_name):
            return KernelSpec(
                # --quiet: the kernel's own start-up warnings are not the notebook's output
                argv=[sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}",
                      "--quiet", "--Application.log_level=40"],
                display_name=f"Python ({sys.executable})", language="python",
                name=kernel_name, resource_dir="")

    return KernelManager(kernel_name="python3", kernel_spec_manager=ThisInterpreterSpecs())


def _failing_cell(notebook, source_text: str):
    """Index (0-based, among all cells) and source line of the first errored cell."""
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        if any(out.get("output_type") == "error" for out in cell.get("outputs", [])):
            first_line = cell.source.splitlines()[0] if cell.source else ""
            offset = source_text.find(first_line) if first_line else -1
            line = source_text.count("\n", 0, offset) + 1 if offset >= 0 else None
            return index, line
    return None, None


def execute_notebook(source: Path, timeout: float = DEFAULT_CELL_TIMEOUT,
                     working_dir: Path = REPO_ROOT):
    """Execute one jupytext notebook in a fresh kernel.

    Parameters
    ----------
    source : Path
        Percent-format ``.py`` notebook.
    timeout : float
        Seconds allowed per cell.
    working_dir : Path
        Kernel working directory (the repository root, so relative paths such
        as ``generated_c/`` resolve).

    Returns
    -------
    nbformat.NotebookNode
        The executed notebook.

    Raises
    ------
    NotebookError
        If a cell raises; ``error.notebook_node`` holds the partial notebook.
    """
    import jupytext
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    source = Path(source)
    notebook = jupytext.read(source)
    client = NotebookClient(notebook, km=_kernel_manager(), timeout=timeout,
                            allow_errors=False,
                            resources={"metadata": {"path": str(working_dir)}})
    try:
        client.execute()
    except CellExecutionError as exc:
        cell, line = _failing_cell(notebook, source.read_text(encoding="utf-8"))
        detail = f"{exc.ename}: {exc.evalue}" if getattr(exc, "ename", None) else str(exc)
        error = NotebookError(source.name, cell, line, detail)
        error.notebook_node = notebook
        raise error from None
    return notebook


def render_html(notebook, target: Path, mathjax_url: str) -> None:
    """Write ``notebook`` as a standalone HTML page (figures embedded), MathJax from
    ``mathjax_url`` (relative to the page: the local copy of :mod:`reports.mathjax`)."""
    from nbconvert import HTMLExporter

    # every other script the template would fetch from a CDN (require.js, jQuery, the
    # widget and mermaid renderers: the notebooks use none of them) is an empty data URL
    offline = {name: NO_SCRIPT for name in ("require_js_url", "jquery_url",
                                             "jupyter_widgets_base_url", "widget_renderer_url",
                                             "mermaid_js_url", "mermaid_layout_elk_js_url")}
    exporter = HTMLExporter(mathjax_url=mathjax_url, **offline)
    body, _ = exporter.from_notebook_node(notebook)
    target.write_text(body, encoding="utf-8")


def build_notebooks(sources: list[Path], output_dir: Path, html: bool = True,
                    timeout: float = DEFAULT_CELL_TIMEOUT,
                    machine: Path | None = None) -> list[NotebookError]:
    """Execute, save and render ``sources``; returns the errors (empty if all ran).

    ``machine``: a machine folder whose parameters the notebooks derive from
    (passed to the kernels as ``HYDROSMC_MACHINE``).
    """
    import nbformat

    output_dir.mkdir(parents=True, exist_ok=True)
    mathjax_url = install_mathjax(output_dir) if html else ""
    previous = os.environ.get(MACHINE_ENVIRONMENT)
    if machine is not None:
        os.environ[MACHINE_ENVIRONMENT] = str(Path(machine).resolve())
    else:
        os.environ.pop(MACHINE_ENVIRONMENT, None)
    try:
        return _build(sources, output_dir, html, timeout, mathjax_url, nbformat)
    finally:
        if previous is None:
            os.environ.pop(MACHINE_ENVIRONMENT, None)
        else:
            os.environ[MACHINE_ENVIRONMENT] = previous


def _build(sources, output_dir: Path, html: bool, timeout: float, mathjax_url: str,
           nbformat) -> list[NotebookError]:
    # nbclient and nbconvert log routine chatter (kernel name, image alt text)
    # through traitlets at INFO/WARNING; keep the command's output to progress
    logging.getLogger("traitlets").setLevel(logging.ERROR)
    errors = []
    for source in sources:
        started = time.perf_counter()
        log.info("executing %s", source.name)
        target = output_dir / f"{source.stem}.ipynb"
        try:
            notebook = execute_notebook(source, timeout=timeout)
        except NotebookError as error:
            log.error("%s", error)
            nbformat.write(error.notebook_node, target)
            log.error("partially executed notebook left in %s", target)
            errors.append(error)
            continue
        nbformat.write(notebook, target)
        if html:
            render_html(notebook, target.with_suffix(".html"), mathjax_url)
        log.info("wrote %s%s (%.1f s)", target, " and .html" if html else "",
                 time.perf_counter() - started)
    return errors
