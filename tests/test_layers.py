"""The package's layers import downward only (docs/conventions.md, "Layers").

Read from the source, not from a running interpreter, so that an import hidden inside a function
counts too: every ``tensegrity_mj`` import must sit at the top of its module, point to the same or
a lower layer, and the module graph must have no circle. A second check imports every module on
its own in a fresh interpreter, so no module works only because another was imported first.

Run ``python -m pytest tests/test_layers.py -q``; a failure names the module and the import.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = "tensegrity_mj"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

LAYERS = [
    (
        "ground floor",
        ["errors", "frames", "geometry", "jitcache", "jsonio", "resources", "wording", ""],
    ),
    ("spec and versions", ["spec", "versions"]),
    ("design and run infrastructure", ["network", "properties", "runner", "components"]),
    ("scenario", ["scenario"]),
    ("forces, MJCF and estimation", ["forces", "mjcf", "estimation"]),
    ("trajectory", ["trajectory"]),
    ("solvers and design checks", ["analytic", "sim", "checks"]),
    ("backend registry, stress and the rigid vehicle", ["backends", "stress", "rigid"]),
    ("pictures and flight", ["viz", "flight"]),
    ("one case and re-orientation", ["collision", "reorient"]),
    ("studies and the mission", ["study", "mission"]),
    ("command line", ["cli"]),
    ("entry point", ["__main__"]),
]
"""Lowest first; packages in one layer are siblings that do not import each other. A module's
layer is that of its first name under the package (``study.scale`` is in "studies and the
mission"); the package itself (``""``) only sets the version and the GL backend. The order is the
real graph's: each package sits one layer above the highest package it imports
(:func:`test_layers_follow_the_real_graph`), so the list can be neither stricter than the code
nor hide a dependency; docs/conventions.md, "Layers", is drawn from it."""

LAYER_OF = {name: k for k, (_, names) in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def resolve(node: ast.ImportFrom, module: str, is_package: bool, known: set[str]) -> list[str]:
    """The package modules an import reads (``from . import x`` names submodule x)."""
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not (target == PACKAGE or target.startswith(PACKAGE + ".")):
        return []
    out = []
    for alias in node.names:
        sub = f"{target}.{alias.name}"
        out.append(sub if sub in known else target)
    return out


def layer(module: str) -> int:
    rest = module[len(PACKAGE) + 1 :] if module != PACKAGE else ""
    first = rest.split(".")[0]
    if first not in LAYER_OF:
        raise AssertionError(f"module {module} is in no layer; add it to LAYERS in {__file__}")
    return LAYER_OF[first]


DEFERRED = "# lazy:"
"""The mark of an import deliberately inside a function, so that a command starts without what it
does not run (docs/conventions.md, "Layers"): ``from ..mission.run import run_mission  # lazy:
...``. It still counts in the graph, so it obeys the layers like any other."""


def _deferred(path: Path, node: ast.stmt) -> bool:
    return DEFERRED in path.read_text().splitlines()[node.lineno - 1]


def import_graph() -> tuple[dict[str, set[str]], list[str]]:
    mods = modules()
    known = set(mods)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    problems = []
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name.split(".")[0] == PACKAGE]
            elif isinstance(node, ast.ImportFrom):
                targets = resolve(node, mod, path.name == "__init__.py", known)
            else:
                continue
            if targets and id(node) not in top and not _deferred(path, node):
                problems.append(
                    f"{mod}:{node.lineno} imports {', '.join(targets)} inside a function or block"
                )
            for t in targets:
                if t != mod:
                    graph[mod].add(t)
    return graph, problems


def test_every_package_import_is_at_module_level():
    _, problems = import_graph()
    assert not problems, "imports must sit at the top of the module:\n" + "\n".join(problems)


def test_layers_import_downward_only():
    graph, _ = import_graph()
    upward = [
        f"{a} ({LAYERS[layer(a)][0]}) imports {b} ({LAYERS[layer(b)][0]})"
        for a, targets in graph.items()
        for b in targets
        if layer(b) > layer(a)
    ]
    assert not upward, "upward imports:\n" + "\n".join(sorted(upward))


def first_name(module: str) -> str:
    return module[len(PACKAGE) + 1 :].split(".")[0] if module != PACKAGE else ""


def test_packages_of_one_layer_do_not_import_each_other():
    """Siblings (``reorient`` and ``flight`` on ``rigid``, ``analytic`` and ``mjcf``) share only
    what lies below them; the ground floor's modules and the ``__main__`` entry point may lean on
    their neighbours."""
    graph, _ = import_graph()
    sideways = [
        f"{a} imports {b} (both in {LAYERS[layer(a)][0]})"
        for a, targets in graph.items()
        for b in targets
        if layer(a) == layer(b)
        and layer(a) != 0
        and first_name(a) != first_name(b)
        and first_name(a) != "__main__"
    ]
    assert not sideways, "imports between siblings:\n" + "\n".join(sorted(sideways))


def test_there_is_no_import_circle():
    graph, _ = import_graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    circles = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                circles.append(" -> ".join(stack[stack.index(t) :] + [t]))
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_the_graph_is_read_correctly():
    """The checks above see real edges (a parser that found none would pass them vacuously)."""
    graph, _ = import_graph()
    assert "tensegrity_mj.network" in graph["tensegrity_mj.forces"]
    assert "tensegrity_mj.mjcf.timestep" in graph["tensegrity_mj.mjcf.generator"]
    assert "tensegrity_mj.backends" in graph["tensegrity_mj.cli.options"]
    assert sum(len(t) for t in graph.values()) > 150


def test_every_module_imports_on_its_own():
    """Each module imported first in a clean package state (third-party modules stay cached)."""
    code = f"""
import importlib, sys
names = {sorted(m for m in modules() if not m.endswith("__main__"))!r}
for name in names:
    for m in [m for m in sys.modules if m == "{PACKAGE}" or m.startswith("{PACKAGE}.")]:
        del sys.modules[m]
    importlib.import_module(name)
print(len(names))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert int(out.stdout.split()[-1]) > 50


def _unit(module: str) -> str:
    rest = module[len(PACKAGE) + 1 :] if module != PACKAGE else ""
    return rest.split(".")[0]


def test_layers_follow_the_real_graph():
    """Each package's layer is its longest import path down to the ground floor: a package that
    imports nothing of the package is on the ground floor, any other sits just above the highest
    package it imports. A new import that lifts a package, or a package listed higher than its
    imports need, fails here with the layer it belongs in."""
    graph, _ = import_graph()
    edges: dict[str, set[str]] = {}
    for a, targets in graph.items():
        for b in targets:
            if _unit(a) != _unit(b):
                edges.setdefault(_unit(a), set()).add(_unit(b))
    level: dict[str, int] = {}

    def depth(u: str) -> int:
        if u not in level:
            level[u] = 1 + max((depth(v) for v in edges.get(u, ())), default=-1)
        return level[u]

    wrong = [
        f"{u!r} is in layer {LAYER_OF[u]} ({LAYERS[LAYER_OF[u]][0]}); its imports put it in "
        f"layer {depth(u)} ({LAYERS[depth(u)][0] if depth(u) < len(LAYERS) else 'a new one'})"
        for u in sorted({_unit(m) for m in graph})
        if depth(u) != LAYER_OF[u]
    ]
    assert not wrong, "LAYERS does not follow the import graph:\n" + "\n".join(wrong)


def test_the_conventions_page_draws_the_layers():
    """docs/conventions.md, "Layers": item k of its numbered list names the packages of layer k."""
    text = (ROOT.parent / "docs" / "conventions.md").read_text()
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    items = {}
    for line in section.splitlines():
        head = line.split(".", 1)
        if head[0].isdigit() and len(head) == 2:
            items[int(head[0])] = head[1]
            current = int(head[0])
        elif items and line.startswith("   "):
            items[current] += line
    assert sorted(items) == list(range(1, len(LAYERS) + 1)), "one numbered item per layer"
    for k, (name, packages) in enumerate(LAYERS, 1):
        for p in packages:
            shown = "`__init__`" if p == "" else f"`{p}"
            assert shown in items[k], f"item {k} ({name}) does not name {p!r}"
