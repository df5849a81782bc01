"""Sample time as a campaign axis: one parameter file, controller C and loop per tau.

tau is compiled into the controller's C (the observer's Taylor steps, the
STA's Euler step, the filter, the valve-aware lag T = spool lag + tau/2), so
a campaign over ``sample_time_s`` needs one code generation and one build per
distinct tau. :func:`setup_for_sample_time` makes them once per process and
keeps them on disk by content, so a second process (a second local worker, a
Dask worker) finds them built:

* ``build/campaign_tau/params-<sha>.toml``: the campaign's parameter file
  with ``[sampling] sample_time`` replaced, nothing else. Every gain that
  depends on tau follows its rule for that tau because the design derives
  them from this file (design/gain_rules.py: k_0 = 1/(2T) with T = spool lag
  + tau/2, (R1); kp, kv, c_a, L and the STA's constants from it);
* ``build/campaign_tau/c-<sha>/double`` (and ``.../float`` for a float
  variant, :func:`controller_for`): the controller project generated from
  it (``codegen.project.render_project``, the same check
  ``codegen.safety.check_codegen_inputs`` as ``hydrosmc codegen``: a tau the
  design refuses, e.g. an observer load bandwidth above Nyquist, fails the
  campaign with that one-line message before any run);
* the truth plant is the campaign's truth file read against the new design,
  so its sample time is tau as well and it picks its own substeps.

The folders are made atomically (``cbuild.compiler.build_once``), so two
processes that race build twice but never see a half-written folder.
"""
from __future__ import annotations

import hashlib
import logging
import os
import re
from pathlib import Path

from cbuild.compiler import build_once
from codegen.manifest import MANIFEST_NAME, REPO_ROOT, sha256_file
from codegen.project import _rendered
from codegen.writer import write_tree_atomically
from design import load_params

from ..setup import Setup, make_setup

LOG = logging.getLogger(__name__)

CACHE_ROOT = REPO_ROOT / "build" / "campaign_tau"
#: ``sample_time = <value>`` in the parameter file's [sampling] table.
_SAMPLE_TIME_LINE = re.compile(r"^(sample_time\s*=\s*)([^\s#]+)", re.MULTILINE)


def params_text_for(text: str, sample_time: float, source: str) -> str:
    """The parameter file ``text`` with its one ``sample_time`` replaced by ``sample_time`` [s]."""
    new_text, count = _SAMPLE_TIME_LINE.subn(lambda m: m.group(1) + repr(float(sample_time)),
                                              text)
    if count != 1:
        raise ValueError(f"{source}: sampling.sample_time: expected one 'sample_time = ...' "
                         f"line to replace, found {count}")
    return new_text


def params_file_for(params_path: Path, sample_time: float, root: Path = CACHE_ROOT) -> Path:
    """The content-addressed copy of ``params_path`` at ``sample_time`` (written once)."""
    text = params_text_for(Path(params_path).read_text(encoding="utf-8"), sample_time,
                           str(params_path))
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    path = Path(root) / f"params-{digest}.toml"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, path)          # the same content from every process
    params = load_params(path)
    if params.sample_time != float(sample_time):
        raise ValueError(f"{path}: sampling.sample_time reads {params.sample_time!r}, "
                         f"not {sample_time!r}")
    return path


def controller_for(params_path: Path, root: Path = CACHE_ROOT, precision: str = "double") -> Path:
    """The controller project of ``params_path`` in ``precision``, generated once: its folder.

    Rendered through the cache the staleness check (``cbuild.binding.ensure_fresh``)
    uses, so a process renders each tau once. The folder is named by the
    rendered manifest (it hashes every file): a changed design or generator
    gets a new folder instead of a stale one.
    """
    files = _rendered(precision, str(params_path), sha256_file(params_path))
    digest = hashlib.sha256(files[MANIFEST_NAME]).hexdigest()[:16]

    def populate(scratch: Path) -> None:
        write_tree_atomically(files, scratch / precision)

    return build_once(Path(root) / f"c-{digest}", populate) / precision


def setup_for_sample_time(base: Setup, sample_time: float, root: Path = CACHE_ROOT) -> Setup:
    """A setup like ``base`` (its parameter and truth files, machine) at ``sample_time`` [s].

    Raises
    ------
    design.parameters.ParameterError, codegen.safety.InconsistentParameters
        The design refuses the parameter file at this tau (one line naming the
        file and key).
    """
    if base.params_path is None:
        raise ValueError("a sample-time campaign needs a setup made from a parameter file")
    params_path = params_file_for(base.params_path, sample_time, root)
    c_dir = controller_for(params_path, root)
    truth_path = base.truth.source if base.truth.source else None
    LOG.info("sample time %g ms: %s, C in %s", sample_time * 1e3, params_path, c_dir)
    return make_setup(params_path=params_path, truth_path=truth_path, c_source=c_dir)
