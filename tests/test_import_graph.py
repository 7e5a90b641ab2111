"""No import circles in the engine, and no import that runs up its layers.

The graph is read from the source (``ast``), not from a running interpreter, so it holds every import: those at
the top of a module, those inside functions (deferred to keep start-up light, but a dependency all the same) and
the names a package exports lazily through :func:`core.lazy.lazy_exports` (``from core.diffusion import
SampleRequest`` is an import of ``core.diffusion.sampler``). A module's implicit import of its own parent
package is not an edge: Python runs a package's ``__init__`` before its submodules whatever they import.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _modules(root: Path, packages) -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (file, is a package)}`` for every ``.py`` file of ``packages`` under ``root``."""
    out = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def _lazy_exports(tree: ast.Module) -> dict[str, str]:
    """``{name: submodule}`` declared by a ``lazy_exports(__name__, {...})`` call in a package's ``__init__``."""
    assigned = {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
                for t in node.targets if isinstance(t, ast.Name)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "lazy_exports":
            table = node.args[1]
            table = assigned.get(table.id, table) if isinstance(table, ast.Name) else table
            return {name: module for module, names in ast.literal_eval(table).items() for name in names}
    return {}


def import_graph(root: Path, packages) -> dict[str, set[str]]:
    """``{module: the modules of packages it imports}``."""
    modules = _modules(root, packages)
    trees = {name: ast.parse(path.read_text(encoding="utf-8"), str(path)) for name, (path, _) in modules.items()}
    lazy = {name: _lazy_exports(trees[name]) for name, (_, is_package) in modules.items() if is_package}

    def module_of(dotted: str) -> str | None:
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    def target(base: str, name: str) -> str | None:
        if f"{base}.{name}" in modules:                       # a submodule
            return f"{base}.{name}"
        if name in lazy.get(base, {}):                         # a name the package exports lazily
            return f"{base}.{lazy[base][name]}"
        return module_of(base)

    graph = {}
    for name, (_, is_package) in modules.items():
        here = name if is_package else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(trees[name]):
            if isinstance(node, ast.Import):
                edges |= {module_of(a.name) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = here.split(".")[:len(here.split(".")) - (node.level - 1)]
                    base = ".".join(parts + ([node.module] if node.module else []))
                else:
                    base = node.module
                edges |= {target(base, a.name) for a in node.names}
        graph[name] = {e for e in edges if e is not None and e != name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles: each set of modules that reach one another (Tarjan's strongly connected components)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def _describe(found, graph) -> str:
    return "\n".join(", ".join(f"{m} -> {sorted(graph[m] & set(c))}" for m in c) for c in found)


def test_core_has_no_import_circle():
    graph = import_graph(ROOT, ["core"])
    assert "core.data.loaders" in graph and len(graph) > 50
    found = circles(graph)
    assert not found, "import circles in core/:\n" + _describe(found, graph)


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_circles_through_deferred_imports_and_lazy_exports_are_found(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/loaders.py": "def load():\n    from pkg.bvh import load_bvh\n",     # deferred, inside a function
        "pkg/bvh.py": "from .loaders import load\n",
        "pkg/errors.py": "class E(ValueError): pass\n",
        "pkg/lazy/__init__.py": "from core.lazy import lazy_exports\n"
                                "_EXPORTS = {'a': ('A',), 'b': ('B',)}\n"
                                "__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)\n",
        "pkg/lazy/a.py": "from pkg.lazy import B\nA = 1\n",
        "pkg/lazy/b.py": "from pkg import errors\nB = 2\n",
        "pkg/lazy/c.py": "from pkg.lazy import A\n",
    })
    graph = import_graph(tmp_path, ["pkg"])
    assert graph["pkg.lazy.a"] == {"pkg.lazy.b"} and graph["pkg.lazy.b"] == {"pkg.errors"}
    assert circles(graph) == [["pkg.bvh", "pkg.loaders"]]
    _write(tmp_path, {"pkg/lazy/b.py": "import pkg.lazy.c\nB = 2\n"})
    assert circles(import_graph(tmp_path, ["pkg"])) == [["pkg.bvh", "pkg.loaders"],
                                                        ["pkg.lazy.a", "pkg.lazy.b", "pkg.lazy.c"]]


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for n in graph.get(todo.pop(), ()):
            if n not in seen:
                seen.add(n)
                todo.append(n)
    return seen


def test_the_editing_model_and_its_project_files_reach_nothing_of_the_engine():
    """``core/editing`` is the editor's data and ``core/project`` its files: no module of them imports
    ``core/diffusion``, directly or through another module (the pins' ``Constraint`` is ``core.constraints``,
    which both use)."""
    graph = import_graph(ROOT, ["core"])
    editing = [m for m in graph if m.split(".")[:2] in (["core", "editing"], ["core", "project"])]
    assert "core.project.mapping" in editing and "core.editing.display" in editing
    bad = {m: sorted(x for x in _reachable(graph, m) if x.split(".")[:2] == ["core", "diffusion"]) for m in editing}
    assert not {m: b for m, b in bad.items() if b}, f"core/editing or core/project reaches core/diffusion: {bad}"
    assert "core.constraints" in graph["core.editing.pins"]


# The layers of core, bottom first. A module imports its own package (``core.io.npz`` -> ``core.io.atomic``) and
# the packages of lower layers; never one of its own layer's other packages, never one above. A new package or
# top-level module takes the lowest layer above everything it imports.
LAYERS = (
    ("lazy", "limits", "names", "paths", "device", "skeleton", "motion_repr"),    # plain values, nothing of core
    ("constraints", "request_settings", "regular_files", "bone_rotations", "foot_cleanup"),
    ("character", "plausibility"),                     # the dancer's bones and floor (on the foot IK); is it a person
    ("rig", "features"),
    ("metrics", "model"),
    ("io", "diffusion", "inbetweening"),              # files; the samplers; the pins' most likely in-between
    ("data", "editing", "testing"),                   # loaders; the editor's Qt-free model; tiny test checkpoints
    ("project", "pipeline"),                          # project files (the editor's model stored); the one Pipeline
    ("train", "evaluation", "live"),
    ("cli",),
)


def _package(module: str) -> str | None:
    """``core.io.npz`` -> ``io``; ``core.rig`` -> ``rig``; the root package ``core`` itself -> None."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def layer_violations(graph: dict[str, set[str]], layers=LAYERS) -> list[str]:
    """Every import of ``graph`` that goes to another package of its own layer or of a higher one, and every
    package that no layer names, in words."""
    rank = {package: i for i, layer in enumerate(layers) for package in layer}
    found = sorted({f"{p} is in no layer of LAYERS" for m in graph if (p := _package(m)) and p not in rank})
    for module, targets in sorted(graph.items()):
        here = _package(module)
        for target in sorted(targets):
            there = _package(target)
            if here in rank and there in rank and here != there and rank[there] >= rank[here]:
                way = "up" if rank[there] > rank[here] else "sideways"
                found.append(f"{module} imports {target}: {way} from layer {rank[here]} ({here}) to {rank[there]} "
                             f"({there})")
    return found


def test_no_import_runs_up_a_layer():
    graph = import_graph(ROOT, ["core"])
    found = layer_violations(graph)
    assert not found, "imports against the layers of core/ (tests/test_import_graph.py LAYERS):\n" + "\n".join(found)


def test_the_layer_check_finds_an_import_up_sideways_and_a_package_without_a_layer():
    graph = {"core.io.project": {"core.editing.pins"}, "core.editing.pins": {"core.constraints"},
             "core.rig": {"core.features.beats"}, "core.new": set()}
    assert layer_violations(graph, (("constraints",), ("rig", "features"), ("io",), ("editing",))) == [
        "new is in no layer of LAYERS",
        "core.io.project imports core.editing.pins: up from layer 2 (io) to 3 (editing)",
        "core.rig imports core.features.beats: sideways from layer 1 (rig) to 1 (features)"]


def test_the_engine_imports_nothing_of_the_gui():
    graph = import_graph(ROOT, ["core", "mofusion_gui"])
    bad = sorted(f"{m} -> {t}" for m, ts in graph.items() if m.split(".")[0] == "core"
                 for t in ts if t.split(".")[0] == "mofusion_gui")
    assert "mofusion_gui.main_window" in graph and not bad, bad


def test_only_the_main_window_imports_the_controllers():
    """Views and the controls dock take plain values; the window wires the controllers to them (a view that imported
    a controller for a constant, as the controls once took ``MAX_SEED``, would lean on the layer that drives it)."""
    graph = import_graph(ROOT, ["mofusion_gui"])
    bad = sorted(f"{m} -> {t}" for m, ts in graph.items() for t in ts if t.startswith("mofusion_gui.controllers")
                 and not m.startswith("mofusion_gui.controllers") and m != "mofusion_gui.main_window")
    assert "mofusion_gui.controls" in graph and not bad, bad
