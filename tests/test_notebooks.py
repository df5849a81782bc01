"""Every derivation notebook executes without a cell error (its asserts hold).

The notebooks carry the asserts a reviewer wants checked (identities, pole
locations, slopes), so a wrong derivation fails here. The runner itself is
tested on tiny notebooks written to a temporary directory.
"""
from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

import pytest

from hydrosmc import cli
from hydrosmc.commands import notebooks as command
from reports import notebooks as runner

SOURCES = runner.notebook_sources()


@pytest.mark.slow   # each notebook runs in its own kernel (5-20 s)
@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_executes_without_cell_error(source):
    try:
        notebook = runner.execute_notebook(source)
    except runner.NotebookError as error:
        pytest.fail(str(error), pytrace=False)
    code_cells = [c for c in notebook.cells if c.cell_type == "code"]
    assert code_cells and all(c.get("execution_count") for c in code_cells)


def test_notebooks_are_found_in_order():
    names = [p.name for p in SOURCES]
    assert names == sorted(names)
    assert names == ["01_plant_model.py", "02_exact_linearization.py", "03_cascade_design.py",
                     "04_hosm_observer.py", "05_friction_identification.py",
                     "06_generated_code.py"]


GOOD = '''# %% [markdown]
# # Tiny notebook
# A sentence only this notebook has.

# %%
import sys
value = 6 * 7
print(sys.executable)

# %%
assert value == 42
'''

BAD = '''# %%
ok = 1

# %%
assert ok == 2, "deliberately wrong derivation"
'''


def _args(tmp_path, **overrides):
    parser = argparse.ArgumentParser()
    command.configure(parser)
    args = parser.parse_args(["--source-dir", str(tmp_path / "src"),
                              "--output-dir", str(tmp_path / "out")])
    for key, value in overrides.items():
        setattr(args, key, value)
    return args


def test_run_writes_executed_notebook_and_html(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "01_tiny.py").write_text(GOOD, encoding="utf-8")
    assert command.run(_args(tmp_path)) == 0
    html = (tmp_path / "out" / "01_tiny.html").read_text(encoding="utf-8")
    assert "A sentence only this notebook has." in html
    import nbformat
    executed = nbformat.read(tmp_path / "out" / "01_tiny.ipynb", as_version=4)
    printed = executed.cells[1].outputs[0].text.strip()
    # the kernel is this interpreter, not whatever "python3" means elsewhere
    import sys
    assert printed == sys.executable


def test_failing_cell_is_reported_with_notebook_cell_and_line(tmp_path, caplog):
    (tmp_path / "src").mkdir()
    source = tmp_path / "src" / "02_bad.py"
    source.write_text(BAD, encoding="utf-8")
    with pytest.raises(runner.NotebookError) as caught:
        runner.execute_notebook(source)
    error = caught.value
    assert (error.notebook, error.cell, error.line) == ("02_bad.py", 1, 5)
    assert "deliberately wrong derivation" in str(error)
    assert command.run(_args(tmp_path)) == 1
    assert "02_bad.py" in caplog.text
    assert (tmp_path / "out" / "02_bad.ipynb").exists()     # left for inspection
    assert not (tmp_path / "out" / "02_bad.html").exists()


MATH = '''# %% [markdown]
# The force $F_L = A_k (p_A - \\alpha p_B)$.

# %%
import os
from design.machine import notebook_params_file
print(os.environ.get("HYDROSMC_MACHINE"), notebook_params_file())
'''


def test_html_renders_equations_with_the_local_mathjax(tmp_path):
    """No CDN: the page loads MathJax from the copy next to it, which has its config."""
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "01_math.py").write_text(MATH, encoding="utf-8")
    assert command.run(_args(tmp_path)) == 0
    html = (tmp_path / "out" / "01_math.html").read_text(encoding="utf-8")
    scripts = re.findall(r'<script[^>]*src="([^"]+)"', html)
    mathjax = [src for src in scripts if "MathJax" in src]
    assert mathjax == ["mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe"]
    assert not [src for src in scripts if "://" in src]          # nothing from the network
    assert "cdnjs" not in html and "cdn.jsdelivr" not in html
    assert (tmp_path / "out" / "mathjax" / "MathJax.js").is_file()
    assert (tmp_path / "out" / "mathjax" / "config" / "TeX-AMS-MML_HTMLorMML-full.js").is_file()
    assert "F_L = A_k (p_A - \\alpha p_B)" in html                # the TeX MathJax typesets


def test_machine_reaches_the_kernel_and_only_it(tmp_path):
    machine = tmp_path / "press"
    datasheet = Path(__file__).resolve().parent.parent / "examples/servo_press/datasheet.toml"
    assert cli.main(["machine", "new", str(datasheet), "--out", str(machine)]) == 0
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "01_math.py").write_text(MATH, encoding="utf-8")
    assert command.run(_args(tmp_path, machine=machine, no_html=True)) == 0
    import nbformat
    executed = nbformat.read(tmp_path / "out" / "01_math.ipynb", as_version=4)
    printed = executed.cells[1].outputs[0].text.split()
    assert printed == [str(machine.resolve()), str(machine.resolve() / "params.toml")]
    assert "HYDROSMC_MACHINE" not in os.environ                   # this process unchanged


@pytest.mark.slow   # six kernels, the boom's C built in both precisions
def test_every_notebook_executes_on_a_machine(tmp_path):
    machine = tmp_path / "boom"
    datasheet = Path(__file__).resolve().parent.parent / "examples/mobile_boom/datasheet.toml"
    assert cli.main(["machine", "new", str(datasheet), "--out", str(machine)]) == 0
    for precision in ("double", "float"):
        assert cli.main(["codegen", "--machine", str(machine), "--precision", precision]) == 0
    errors = runner.build_notebooks(SOURCES, tmp_path / "out", html=False, machine=machine)
    assert not errors, [str(e) for e in errors]
