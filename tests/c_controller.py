"""Test helper: a generated C controller (``drifter_controller``'s API) driven through a ctypes shim."""

from __future__ import annotations

import ctypes


class ShimController:
    """``restart``, ``reframe``, ``changed`` and ``failures`` of a C controller whose shim
    exports ``shim_restart``, ``shim_reframe``, ``shim_changed`` and ``shim_failures`` over
    its state buffer."""

    lib: ctypes.CDLL
    state: ctypes.Array

    def restart(self) -> None:
        self.lib.shim_restart(self.state)

    def reframe(self, shift: float) -> None:
        self.lib.shim_reframe(self.state, ctypes.c_double(shift))

    @property
    def changed(self) -> bool:
        return bool(self.lib.shim_changed(self.state))

    @property
    def failures(self) -> int:
        return self.lib.shim_failures(self.state)
