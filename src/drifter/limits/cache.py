"""The file cache of the physical limits: one JSON file per limit, keyed by all that sets it.

An entry is the file ``<key>.json`` in :func:`cache_dir`, holding
``{"request": ..., "result": ...}``. The request is everything the answer depends on
(the caller's parameters, settings and tolerance, plus this module's :data:`FORMAT` and
the package version); the key is a hash of it, and a file is used only if the request
stored in it is the one asked for. A file that cannot be read, is not valid JSON, or
holds anything else than such an entry counts as absent: the limit is recomputed and
the file replaced. Files are written atomically (:func:`drifter.io.atomic_write`), so a
reader, or a second process writing the same entry, never sees a partial file.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from drifter import _version
from drifter.io import atomic_write

__all__ = ["FORMAT", "cache_dir", "entry_path", "load", "store"]

# Bump when the formulation or the entry layout changes (the settings are keyed already).
# 4: the direct solve uses the plant's valve law (dp0 < 0 no longer clamped at 0).
FORMAT = 4

R = TypeVar("R")


def cache_dir() -> Path:
    """``$DRIFTER_CACHE_DIR/limits``, or ``~/.cache/drifter/limits`` if that is not set."""
    env = os.environ.get("DRIFTER_CACHE_DIR")
    base = Path(env) if env else Path.home() / ".cache" / "drifter"
    return base / "limits"


def _stored_request(request: Mapping[str, Any]) -> Any:
    """The request as it reads back from JSON, with the format and the package version."""
    full = {**request, "format": FORMAT, "version": _version.__version__}
    return json.loads(json.dumps(full, sort_keys=True, allow_nan=False))


def entry_path(request: Mapping[str, Any], directory: Path | None = None) -> Path:
    """The file of the entry for ``request`` (JSON data), in ``directory`` or :func:`cache_dir`."""
    blob = json.dumps(_stored_request(request), sort_keys=True)
    key = hashlib.sha256(blob.encode()).hexdigest()[:32]
    return (directory or cache_dir()) / f"{key}.json"


def load(request: Mapping[str, Any], parse: Callable[[Any], R],
         directory: Path | None = None) -> R | None:
    """The cached answer to ``request``, or ``None`` if there is no usable entry.

    ``parse`` turns the stored result into the answer and raises ``ValueError`` on
    malformed data; such an entry, like any unreadable one, is ``None``.
    """
    try:
        entry = json.loads(entry_path(request, directory).read_bytes())
    except (OSError, ValueError, RecursionError):  # absent, unreadable, not JSON, too deep
        return None
    if not isinstance(entry, dict) or entry.get("request") != _stored_request(request):
        return None
    try:
        return parse(entry.get("result"))
    except ValueError:
        return None


def store(request: Mapping[str, Any], result: Any, directory: Path | None = None) -> None:
    """Write the entry for ``request`` atomically; warn (and go on) if the file cannot be written."""
    path = entry_path(request, directory)
    data = json.dumps({"request": _stored_request(request), "result": result})
    try:
        atomic_write(path, data)
    except OSError as exc:
        warnings.warn(f"could not write the limits cache {path}: {exc}", stacklevel=3)
