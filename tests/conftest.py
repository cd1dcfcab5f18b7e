"""Test-session settings.

- In CI (CI=true) hypothesis explores the same examples every run, so a landing never
  depends on the draw; locally each run draws new ones.
- Tests never write into the user's physical-limit cache: the whole session (module
  fixtures included) writes into a temporary folder, and every test into its own.
"""

import os
import tempfile

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

_SESSION_CACHE = tempfile.TemporaryDirectory(prefix="drifter-test-cache-")


def pytest_configure(config: pytest.Config) -> None:
    os.environ["DRIFTER_CACHE_DIR"] = _SESSION_CACHE.name


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
