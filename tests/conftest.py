"""Test-session settings.

- In CI (CI=true) hypothesis explores the same examples every run, so a landing never
  depends on the draw; locally each run draws new ones.
- Every test writes the physical-limit cache into its own temporary folder, never into
  the user's (``DRIFTER_CACHE_DIR``).
"""

import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("DRIFTER_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
