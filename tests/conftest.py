"""Test-session settings.

- In CI (CI=true) hypothesis explores the same examples every run, so a landing never
  depends on the draw; locally each run draws new ones.
- Tests never write into the user's physical-limit cache: the whole session (module
  fixtures included) writes into a temporary folder, and every test into its own.
- Every test leaves drifter's registries as it found them: what a test or a page's example
  registers (a controller, a water model of its own) is gone after it.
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


@pytest.fixture(autouse=True)
def _registries_restored():
    from drifter.controllers.base import REGISTRY as controllers
    from drifter.estimators.base import REGISTRY as estimators
    from drifter.pilot import PRESETS as pilots
    from drifter.plant import REGISTRY as plants
    from drifter.safety.faults import REGISTRY as faults
    from drifter.sea.water import REGISTRY as water

    registries = (controllers, estimators, faults, pilots, plants, water)
    for registry in registries:
        registry.names()  # the built-ins registered first
    saved = [dict(registry._entries) for registry in registries]
    yield
    for registry, entries in zip(registries, saved, strict=True):
        registry._entries.clear()
        registry._entries.update(entries)
