"""MathJax for the notebook HTML, from a local copy: equations render offline, no CDN.

nbconvert's HTML template loads MathJax 2 from a CDN by default
(``HTMLExporter.mathjax_url``). The static MathJax 2.7 that the PyPI package
``jupyter-server-mathjax`` ships (installed by ``make venv`` without its
server dependencies: only its ``static/`` folder is used, the module is never
imported) is copied next to the HTML (``<output>/mathjax/``) and the pages
point at it with a relative URL, so the folder can be opened, moved or
archived without a network.
"""
from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

PACKAGE = "jupyter_server_mathjax"
#: The combined configuration the copy provides (TeX and MathML in, HTML-CSS out).
CONFIG = "TeX-AMS-MML_HTMLorMML-full"
FOLDER = "mathjax"
#: Sub-folders of MathJax's static tree the pages need (its localizations but English
#: are left out: MathJax asks for them only in other languages).
NEEDED = ("config", "extensions", "fonts", "jax", "localization/en")


class MathJaxMissing(RuntimeError):
    """The local MathJax copy is not installed (one-line message with the fix)."""


def mathjax_static() -> Path:
    """The static MathJax folder of the installed ``jupyter-server-mathjax``.

    Located without importing the package (its ``__init__`` needs jupyter_server).
    """
    spec = importlib.util.find_spec(PACKAGE)
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    static = Path(locations[0]) / "static" if locations else None
    if static is None or not (static / "MathJax.js").is_file():
        raise MathJaxMissing(
            "no local MathJax for offline equations: `make venv` installs it, or "
            "`pip install --no-deps jupyter-server-mathjax==0.2.6`")
    return static


def install_mathjax(output_dir: Path) -> str:
    """Copy MathJax into ``output_dir/mathjax`` (once) and return the pages' relative URL."""
    static = mathjax_static()
    target = Path(output_dir) / FOLDER
    if not (target / "MathJax.js").is_file() or (
            (target / "MathJax.js").read_bytes() != (static / "MathJax.js").read_bytes()):
        shutil.rmtree(target, ignore_errors=True)
        target.mkdir(parents=True)
        shutil.copy2(static / "MathJax.js", target / "MathJax.js")
        shutil.copy2(static / "LICENSE", target / "LICENSE")
        for sub in NEEDED:
            shutil.copytree(static / sub, target / sub)
    if not (target / "config" / f"{CONFIG}.js").is_file():
        raise MathJaxMissing(f"{target}: the MathJax copy has no config {CONFIG}")
    return f"{FOLDER}/MathJax.js?config={CONFIG},Safe"
