"""The documentation: the site builds without a warning, and every example in it runs.

- the Sphinx site (``docs/``, MyST pages, autodoc API reference) builds with warnings as
  errors (a page left out of the index is a warning too);
- the Python examples of the README and of the pages run as written;
- the Examples sections of the docstrings pass as doctests;
- the scripts that make the pages' figures and tables run.
"""

from __future__ import annotations

import doctest
import importlib
import os
import pkgutil
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

import drifter

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
_PYTHON_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


@pytest.mark.slow
def test_site_builds_without_warnings(tmp_path):
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html", str(DOCS),
           str(tmp_path / "site")]
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr[-4000:]
    assert "Warning" not in done.stderr and "WARNING" not in done.stderr, done.stderr[-4000:]
    reference = list((tmp_path / "site" / "api").glob("*.html"))
    assert sum(p.stat().st_size for p in reference) > 300_000  # the API reference is there


def _blocks(path: Path) -> list[str]:
    return _PYTHON_BLOCK.findall(path.read_text())


_PAGES = [p for p in (ROOT / "README.md", *sorted(DOCS.glob("*.md"))) if _blocks(p)]


@pytest.mark.slow
@pytest.mark.parametrize("page", _PAGES, ids=[p.name for p in _PAGES])
def test_python_examples_of_the_pages_run(page, tmp_path, monkeypatch):
    blocks = _blocks(page)
    monkeypatch.chdir(tmp_path)  # examples write files where they run
    monkeypatch.setattr("matplotlib.pyplot.show", lambda *a, **k: None)
    namespace = {"__name__": "__example__"}  # a page's examples run in order, as in one session
    for code in blocks:
        # as written: not under this module's __future__ imports (a dataclass in an example
        # reads its annotations as a user's script would)
        exec(compile(code, page.name, "exec", dont_inherit=True), namespace)


def _modules() -> list[str]:
    names = [drifter.__name__]
    names += [m.name for m in pkgutil.walk_packages(drifter.__path__, "drifter.")]
    return names


def test_docstring_examples_pass(capsys):
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tried = 0
    for name in _modules():
        for test in finder.find(importlib.import_module(name)):
            tried += len(test.examples)
            runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, capsys.readouterr().out[-4000:]
    assert tried >= 10  # the Examples sections were found


@pytest.mark.parametrize("script", sorted(p.name for p in (DOCS / "examples").glob("*.py")))
def test_example_scripts_run(script, tmp_path, monkeypatch):
    path = DOCS / "examples" / script
    figure = "--out" in path.read_text()  # a script that makes a figure writes it to --out
    monkeypatch.setattr(sys, "argv", [script, *(["--out", str(tmp_path)] if figure else [])])
    runpy.run_path(str(path), run_name="__main__")
    assert bool(list(tmp_path.glob("*.png"))) == figure
