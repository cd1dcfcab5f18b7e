"""The package's layers, read from the source: no module imports a layer above its own.

Every module under ``src/drifter`` is parsed (``ast``, nothing imported) and each of its
``drifter`` imports collected: at module level, inside functions and under
``TYPE_CHECKING``, and the lazy ones named as strings (a registry's ``"module:attr"``
entry, its ``builtins=`` module, ``importlib.import_module(f"drifter.commands.{name}")``).
A module belongs to its top-level unit (``drifter.safety.faults.models`` to ``safety``),
each unit to one layer of :data:`LAYERS`; a module may import its own layer and the ones
below, never one above, and no two units import each other, directly or round a cycle.
``docs/architecture.md`` draws the same layers.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src"
PACKAGE = SRC / "drifter"

# From the bottom up. A unit is a top-level module or package of drifter ("drifter" is
# the package's own __init__: the public names, at the top).
LAYERS: list[tuple[str, set[str]]] = [
    # the laws, the parameters and the house's tools: no model, no loop
    ("foundation", {"_version", "physics", "params", "options", "registry", "io", "seeding", "progress",
                    "parallel", "cf", "logs", "report"}),
    # the drifter and its world as models: the plant (the truth), the controllers' model and
    # its linearization, the sea, the sensors, the actuator's energy
    ("models", {"model", "linear", "plant", "sea", "sensors", "energy"}),
    # what runs on board, each alone: controllers, estimators, the planner
    ("onboard", {"controllers", "estimators", "planner"}),
    # the closed loop: the pilot composing them, safety (faults, the supervisor), simulate,
    # a run described once and executed once (runs), its Result and the metrics of one; the
    # pilot as generated C, which runs (its C backend) builds
    ("loop", {"pilot", "safety", "simulate", "runs", "result", "metrics", "embedded"}),
    # what the loop is put to: missions and scenarios, the runtime and the simulated
    # drifter, the RL environment, identification, the physical limit
    ("applications", {"missions", "runtime", "envs", "identify", "limits"}),
    # Monte Carlo over runs
    ("campaign", {"campaign"}),
    # choosing options (the paper's grid; Optuna over campaigns) and the paper's studies
    ("studies", {"tuning", "experiments"}),
    # the command line and the package's public face
    ("front", {"commands", "cli", "__main__", "drifter"}),
]

# Old import paths kept for users: each re-exports its new home and nothing in src uses it.
COMPAT = {
    "drifter.supervisor": "drifter.safety.supervisor",
    "drifter.faults": "drifter.safety.faults",
    "drifter.faults.models": "drifter.safety.faults.models",
    "drifter.faults.hardware": "drifter.safety.faults.hardware",
    "drifter.mission": "drifter.missions.mission",
    "drifter.scenario": "drifter.missions.scenario",
    "drifter.experiments.tuning": "drifter.tuning.grid",
}
# The units of the old paths sit in the layer of their new homes.
COMPAT_UNITS = {"supervisor": "safety", "faults": "safety", "mission": "missions", "scenario": "missions"}

_NAMED = re.compile(r"drifter(\.[A-Za-z_]\w*)+(:[A-Za-z_][\w.]*)?")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(dotted: str) -> bool:
    base = SRC.joinpath(*dotted.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def _imports(path: Path) -> set[str]:
    """Every drifter module ``path`` imports, anywhere in it, or names to be imported."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolved against the module's package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # "from drifter import physics" imports the module drifter.physics
            subs = [f"{module}.{a.name}" for a in node.names if _is_module(f"{module}.{a.name}")]
            found.update(subs or [module])
            if subs and len(subs) < len(node.names):
                found.add(module)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _NAMED.fullmatch(node.value):
            found.add(node.value.partition(":")[0])  # "module:attr", builtins="module"
        elif isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
            head = str(node.values[0].value)
            if head.startswith("drifter.") and len(node.values) > 1:  # f"drifter.commands.{name}"
                found.add(head.rstrip("."))
    return {m for m in found if m == "drifter" or m.startswith("drifter.")}


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "drifter"


def _layer_of() -> dict[str, int]:
    index = {unit: i for i, (_, units) in enumerate(LAYERS) for unit in units}
    index.update({old: index[new] for old, new in COMPAT_UNITS.items()})
    return index


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def test_every_unit_has_a_layer_and_every_layer_entry_exists():
    units = {_unit(m) for m in _graph()}
    layered = set(_layer_of())
    assert not units - layered, f"put these in a layer of tests/test_layers.py: {sorted(units - layered)}"
    assert not layered - units, f"no such unit under src/drifter: {sorted(layered - units)}"
    listed = [u for _, group in LAYERS for u in group]
    assert len(listed) == len(set(listed)), "a unit in two layers"


def test_the_imports_are_read():
    graph = _graph()
    assert len(graph) > 100
    assert "drifter.safety.faults" in graph["drifter.simulate"]
    assert "drifter.physics" in graph["drifter.model"]  # from drifter import physics
    assert "drifter.controllers.rate_nlp" in graph["drifter.controllers"]  # a registry's "module:attr"
    assert "drifter.commands" in graph["drifter.cli"]  # import_module(f"drifter.commands.{name}")
    assert "drifter.energy" in graph["drifter.campaign.execute"]


def test_no_module_imports_a_layer_above_its_own():
    layer = _layer_of()
    names = [name for name, _ in LAYERS]
    upward = []
    for module, imported in _graph().items():
        for target in sorted(imported):
            if layer[_unit(target)] > layer[_unit(module)]:
                upward.append(f"{module} ({names[layer[_unit(module)]]}) imports {target} "
                              f"({names[layer[_unit(target)]]})")
    assert not upward, "\n".join(upward)


def test_no_import_cycle_between_units():
    edges: dict[str, set[str]] = {}
    for module, imported in _graph().items():
        edges.setdefault(_unit(module), set()).update(
            _unit(t) for t in imported if _unit(t) != _unit(module))
    cycles = []
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(unit: str, path: list[str]) -> None:
        state[unit] = 1
        for nxt in sorted(edges.get(unit, ())):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[unit] = 2

    for unit in sorted(edges):
        if unit not in state:
            visit(unit, [unit])
    assert not cycles, "\n".join(cycles)


def test_campaign_does_not_import_experiments():
    for module, imported in _graph().items():
        if _unit(module) == "campaign":
            assert not {t for t in imported if _unit(t) in ("experiments", "tuning")}, module


def test_nothing_in_the_package_imports_an_old_path():
    for module, imported in _graph().items():
        if module not in COMPAT:
            assert not imported & set(COMPAT), (module, sorted(imported & set(COMPAT)))


@pytest.mark.parametrize("old", sorted(COMPAT))
def test_an_old_path_re_exports_its_new_home(old):
    before, after = importlib.import_module(old), importlib.import_module(COMPAT[old])
    assert before.__all__
    for name in before.__all__:
        assert getattr(before, name) is getattr(after, name), (old, name)
    assert set(after.__all__) <= set(before.__all__)


def test_the_top_level_names():
    import drifter
    from drifter.metrics import summarize
    from drifter.missions import Mission, load_scenario
    from drifter.safety import make_fault, make_supervisor
    from drifter.sea import Sea
    from drifter.sensors import Sensors

    for obj in (summarize, Mission, load_scenario, make_fault, make_supervisor, Sea, Sensors):
        assert getattr(drifter, obj.__name__) is obj
        assert obj.__name__ in drifter.__all__
