"""No import cycles among the modules of brm_ros and msg_adapters (imports inside functions count too)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("brm_ros", "msg_adapters")


def modules() -> dict:
    """Dotted module name -> source path, for every .py file of the packages."""
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def imports_of(name: str, path: Path, known: dict) -> set:
    """Modules of the packages that ``name`` imports anywhere in its source (explicit imports only)."""
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # "from package import module" imports the module; "from module import name" the module.
            targets = [f"{module}.{alias.name}" if f"{module}.{alias.name}" in known else module
                       for alias in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


def cycles(graph: dict) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_scan_sees_the_imports():
    known = modules()
    assert len(known) > 60
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    assert "brm_ros.planning.roadmap.query" in graph["brm_ros.planning.search.dispatch"]
    assert "brm_ros.planning.planner" in graph["brm_ros"]                 # the front door
    # A cycle, made up, is found.
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    known = modules()
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    assert cycles(graph) == []


#: The packages from the bottom up. A module may import its own package and the layers below it, never a
#: layer above, nor another package of its own layer (function-level imports count). Inside
#: ``brm_ros.planning`` the paper's stages are layers too: world, roadmap, search, then the front
#: door; its ``errors`` and ``jit`` helpers sit below them all.
LAYERS = (
    ("brm_ros.core", "brm_ros.resources"),                       # the paper's math; where the install is
    ("brm_ros.parameters",),                                     # the parameter mechanism, shared model, files
    ("brm_ros.planning.errors", "brm_ros.planning.jit"),
    ("brm_ros.planning.world",),
    ("brm_ros.planning.roadmap",),
    ("brm_ros.planning.search",),
    ("brm_ros.planning",),                                       # planner, plotting, monitoring, schema
    ("brm_ros.localization", "brm_ros.sim", "brm_ros.scenarios", "msg_adapters"),
    ("brm_ros.experiments", "brm_ros.bag"),
    ("brm_ros.nodes",),
    ("brm_ros.demo",),
    ("brm_ros.cli",),
    ("brm_ros",),                                                # the package's front door re-exports
)


def unit_of(module: str) -> str:
    """The most specific entry of :data:`LAYERS` that ``module`` belongs to."""
    best = ""
    for layer in LAYERS:
        for unit in layer:
            if (module == unit or module.startswith(unit + ".")) and len(unit) > len(best):
                best = unit
    assert best, f"{module}: in no layer of LAYERS (add its package)"
    return best


def layer_of(unit: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if unit in layer)


def violations(graph: dict) -> list:
    """Imports that reach up, or sideways into another unit of the same layer."""
    found = []
    for name, targets in graph.items():
        own = unit_of(name)
        for target in targets:
            other = unit_of(target)
            if other != own and layer_of(other) >= layer_of(own):
                found.append(f"{name} -> {target}")
    return sorted(found)


def test_the_layer_check_finds_an_upward_import():
    assert violations({"brm_ros.planning.world.collision": {"brm_ros.planning.search.plan"},
                       "brm_ros.planning.search.plan": set()}) == [
        "brm_ros.planning.world.collision -> brm_ros.planning.search.plan"]
    assert violations({"brm_ros.sim.uwb": {"brm_ros.localization.nlos"}, "brm_ros.localization.nlos": set()})
    assert violations({"brm_ros.cli.plan": {"brm_ros.planning.planner"}}) == []


def test_every_import_goes_down_the_layers():
    known = modules()
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    assert violations(graph) == []


def test_the_package_graph_has_no_cycle():
    known = modules()
    units = {}
    for name, path in known.items():
        for target in imports_of(name, path, known):
            if unit_of(target) != unit_of(name):
                units.setdefault(unit_of(name), set()).add(unit_of(target))
    for unit in {unit_of(name) for name in known}:
        units.setdefault(unit, set())
    assert cycles(units) == []


def test_importing_a_layer_loads_nothing_above_it():
    """At run time too: the front door's names are loaded on first use, not by ``import brm_ros``."""
    import subprocess
    import sys
    code = ("import sys, brm_ros.parameters, brm_ros.core.ekf; "
            "print(' '.join(m for m in sys.modules if m.startswith('brm_ros')))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=ROOT).stdout.split()
    assert {unit_of(m) for m in loaded} <= {"brm_ros", "brm_ros.core", "brm_ros.resources", "brm_ros.parameters"}
    used = subprocess.run([sys.executable, "-c", "from brm_ros import BeliefPlanner; print(BeliefPlanner.__name__)"],
                          capture_output=True, text=True, check=True, cwd=ROOT).stdout.strip()
    assert used == "BeliefPlanner"


def test_the_concept_table_names_modules_that_exist():
    """doc/models.md "Where each paper concept lives" points a reader at files: each must be there,
    and each sub-package of planning/ must appear in it (a move or a rename fails here)."""
    import re

    text = (ROOT / "doc" / "models.md").read_text(encoding="utf-8")
    table = text.split("## Where each paper concept lives", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "`brm_ros/" in line]
    assert len(rows) >= 20, "the table lost its rows"
    for row in rows:
        folder = None
        for name in re.findall(r"`([\w/]+(?:\.py|/))`", row.split(" | ", 1)[1]):
            if name.startswith("brm_ros/"):
                path = ROOT / name
                folder = path if name.endswith("/") else path.parent
            else:   # a module named beside its package or a kernel beside its module, in brackets
                path = folder / name
            assert path.is_file() or path.is_dir(), f"{name}: in the table, not in the package"
    for sub in ("world", "roadmap", "search"):
        assert f"brm_ros/planning/{sub}/" in table, sub
