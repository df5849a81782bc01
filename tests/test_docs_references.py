"""Every test and test file the docs name exists.

The docs back each claim about behaviour with the test or command that shows
it; a test renamed or removed without its doc following would leave a claim
no run backs. This reads README.md and docs/*.md for ``test_<name>`` and
``tests/<file>.py`` and looks them up in tests/.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TEST_NAME = re.compile(r"\btest_\w*[A-Za-z0-9]\b")
TEST_FILE = re.compile(r"\btests/[\w/]+\.py\b")


def _defined_tests() -> set[str]:
    names = set()
    for path in (ROOT / "tests").rglob("*.py"):
        names.update(re.findall(r"^\s*def (test_\w+)", path.read_text(encoding="utf-8"), re.M))
    return names


def test_every_test_the_docs_name_exists():
    defined = _defined_tests()
    missing = []
    for doc in DOCS:
        for name in set(TEST_NAME.findall(doc.read_text(encoding="utf-8"))):
            # a file name (test_x.py) is checked below; a name is a function
            if not (ROOT / "tests" / f"{name}.py").is_file() and name not in defined:
                missing.append(f"{doc.name}: {name}")
    assert missing == []


def test_every_test_file_the_docs_name_exists():
    missing = [f"{doc.name}: {path}" for doc in DOCS
               for path in set(TEST_FILE.findall(doc.read_text(encoding="utf-8")))
               if not (ROOT / path).is_file()]
    assert missing == []


def test_the_check_finds_a_missing_name(tmp_path):
    """The patterns catch a name that is not defined (the check can fail)."""
    text = "backed by `tests/test_nowhere.py::test_a_claim_nobody_tests`"
    assert TEST_NAME.findall(text) == ["test_nowhere", "test_a_claim_nobody_tests"]
    assert "test_a_claim_nobody_tests" not in _defined_tests()
    assert TEST_FILE.findall(text) == ["tests/test_nowhere.py"]
