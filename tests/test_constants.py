"""Each physical and model constant is defined once: ``G`` and the sigmoid steepness in
:mod:`drifter.physics`, imported wherever they are used."""

from __future__ import annotations

import re
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "drifter"


def _definitions(pattern: str) -> list[str]:
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(pattern, line):
                found.append(f"{path.relative_to(SRC)}:{number}")
    return found


def test_g_and_the_sigmoid_steepness_are_defined_once():
    from drifter import linear, physics
    from drifter.controllers import mpc
    from drifter.controllers.mccmpc import MCCMPCOptions
    from drifter.plant import SigmoidPlant
    from drifter.sea import water

    assert _definitions(r"9\.81|9\.80665") == ["physics.py:" + str(_line("physics.py", "G = 9.81"))]
    assert _definitions(r"^\s*(G|KS|SIGMOID_STEEPNESS)\s*(:.*)?=\s*[0-9]") == [
        f"physics.py:{_line('physics.py', 'G = 9.81')}",
        f"physics.py:{_line('physics.py', 'SIGMOID_STEEPNESS = 100.0')}"]
    assert not _definitions(r"ks: float = 100")
    assert water.G is physics.G == 9.81
    defaults = (linear.KS, mpc.KS, MCCMPCOptions().ks, SigmoidPlant().ks)
    assert physics.SIGMOID_STEEPNESS == 100.0 and all(ks == physics.SIGMOID_STEEPNESS for ks in defaults)


def _line(name: str, text: str) -> int:
    lines = (SRC / name).read_text().splitlines()
    return next(i for i, line in enumerate(lines, 1) if line.startswith(text))
