"""Onto hardware: the line protocol, the links, the real-time runtime and the simulated drifter.

- :mod:`~drifter.runtime.protocol`: the sentences (``DRHLO``, ``DRFTR``, ``DRQRY``,
  ``DRCMD``), their checksum, the framing and the counts of what is ignored
  (``docs/protocol.md``);
- :mod:`~drifter.runtime.link`: ``tcp://`` and ``serial://`` links;
- :mod:`~drifter.runtime.runtime`: :class:`Runtime`, the supervised pilot on a link
  (``drifter run``), and its log (:mod:`~drifter.runtime.runlog`);
- :mod:`~drifter.runtime.simserver`: :class:`SimServer`, the exact plant and the sensor
  models served over the protocol (``drifter sim-server``).
"""

from drifter.runtime.link import parse_url
from drifter.runtime.runtime import NoDrifter, RunSummary, Runtime, RuntimeOptions
from drifter.runtime.simserver import ServerOptions, ServerStopped, SimServer

__all__ = ["NoDrifter", "RunSummary", "Runtime", "RuntimeOptions", "ServerOptions", "ServerStopped",
           "SimServer", "parse_url"]
