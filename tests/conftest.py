"""Test-session settings: in CI (CI=true) hypothesis explores the same examples every run,
so a landing never depends on the draw; locally each run draws new ones."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
