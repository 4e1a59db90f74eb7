"""The shape of the code: an acyclic module import graph (lazy imports inside functions count too),
modules of one idea, no private name borrowed across subpackages, the command line on top (nothing outside avc/cli imports it), plant and controllers at
the ground (they import neither avc nor each other). Read from the AST, nothing is imported."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("avc", "jit_cache", "plant", "controllers", "benchmarks")
# a module is split when it does two jobs, not when it crosses a count: about 800 lines is a hint,
# and a module past this many is asked whether it does two jobs (the test names it)
MAX_LINES = 900


def _modules() -> dict:
    """dotted module name -> path, for every .py under the project's packages (None: a folder)."""
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
            for i in range(1, len(parts)):                # a folder without __init__.py: a namespace package
                out.setdefault(".".join(parts[:i]), None)
    return out


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imports_of(name: str, path: Path, known) -> set:
    """The project modules ``name`` imports anywhere in its body. ``from a.b import c`` is an edge to
    ``a.b.c`` when that is a module, else to ``a.b``; relative imports are resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if _is_package(path) else name.rpartition(".")[0]
    found = set()

    def add(mod):
        while mod and mod not in known:           # `import a.b.c` of a non-module attribute: its module
            mod = mod.rpartition(".")[0]
        if mod and mod != name:
            found.add(mod)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            for a in node.names:
                sub = f"{mod}.{a.name}"
                add(sub if sub in known else mod)
    return found


def import_graph() -> dict:
    known = _modules()
    return {name: (imports_of(name, path, known) if path else set()) for name, path in known.items()}


def find_cycle(graph: dict):
    """One import cycle as a list of modules, or None (iterative three-colour depth-first search)."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    for start in sorted(graph):
        if colour[start] != WHITE:
            continue
        stack = [(start, iter(sorted(graph[start])))]
        colour[start] = GREY
        path = [start]
        while stack:
            node, children = stack[-1]
            for child in children:
                if colour.get(child, BLACK) == GREY:
                    return path[path.index(child):] + [child]
                if colour.get(child, BLACK) == WHITE:
                    colour[child] = GREY
                    path.append(child)
                    stack.append((child, iter(sorted(graph[child]))))
                    break
            else:
                colour[node] = BLACK
                path.pop()
                stack.pop()
    return None


def test_cycle_finder_finds_a_planted_cycle():
    """The checker itself: a three-module cycle and a self-contained chain."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_edges_are_read_from_lazy_and_relative_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from .b import f\n\ndef g():\n    from x.y import z\n    import x.w.attr\n")
    known = {"p.m", "p.b", "x.y", "x.y.z", "x.w"}
    assert imports_of("p.m", src, known) == {"p.b", "x.y.z", "x.w"}


def test_import_graph_is_acyclic():
    graph = import_graph()
    assert "avc.cli" in graph and "avc.studies.compare" in graph
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def stale_imports(path: Path, known) -> list:
    """Imports of a project module that does not exist in this tree (an editable install of another
    checkout would otherwise satisfy them silently)."""
    tops = {m.split(".")[0] for m in known}
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names = [node.module]
        else:
            continue
        out += [f"{path.relative_to(ROOT)}:{node.lineno} {n}" for n in names
                if n.split(".")[0] in tops and n not in known]
    return out


def test_every_project_import_names_a_module_of_this_tree():
    known = _modules()
    stale = [s for p in known.values() if p for s in stale_imports(p, known)]
    assert not stale, stale


def test_nothing_outside_the_cli_imports_it():
    offenders = sorted(f"{m} imports {t}" for m, targets in import_graph().items()
                       if not (m == "avc.cli" or m.startswith("avc.cli.") or m == "avc.__main__")
                       for t in targets if t == "avc.cli" or t.startswith("avc.cli."))
    assert not offenders, offenders


@pytest.mark.parametrize("ground", ["plant", "controllers"])
def test_plant_and_controllers_are_the_ground(ground):
    other = {"plant": "controllers", "controllers": "plant"}[ground]
    offenders = sorted(f"{m} imports {t}" for m, targets in import_graph().items()
                       if m == ground or m.startswith(ground + ".")
                       for t in targets if t.split(".")[0] in ("avc", "benchmarks", other))
    assert not offenders, offenders


def test_studies_import_neither_report_nor_cli():
    offenders = sorted(f"{m} imports {t}" for m, targets in import_graph().items()
                       if m.startswith("avc.studies.") or m.startswith("avc.engine.")
                       for t in targets if t.startswith(("avc.report", "avc.cli")))
    assert not offenders, offenders


def test_benchmarks_do_not_import_the_cli():
    offenders = sorted(f"{m} imports {t}" for m, targets in import_graph().items()
                       if m.startswith("benchmarks") for t in targets if t.startswith("avc.cli"))
    assert not offenders, offenders


def test_no_module_over_the_size_limit():
    big = sorted(f"{p.relative_to(ROOT)}: {n} lines" for pkg in ("avc", "plant", "controllers")
                 for p in (ROOT / pkg).rglob("*.py") if (n := len(p.read_text().splitlines())) > MAX_LINES)
    assert not big, big


def _subpackage(module: str) -> str:
    """The subpackage a module belongs to: avc.engine.loop -> avc.engine, plant.loop -> plant."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "avc" and len(parts) > 2 else parts[0]


def test_no_private_name_imported_from_another_subpackage():
    """What one subpackage offers another is public in it: ``from avc.report.plots import _fig`` in
    avc/cli is refused (a private name is free to change under its own subpackage's feet)."""
    known = _modules()
    offenders = []
    for name, path in known.items():
        if path is None or name.startswith("benchmarks"):   # (benchmarks time kernels behind the API)
            continue
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for a in node.names:
                    private = a.name.startswith("_") and not a.name.startswith("__")
                    if private and _subpackage(node.module) != _subpackage(name):
                        offenders.append(f"{name} imports {a.name} from {node.module}")
    assert not offenders, offenders


def test_no_production_module_imports_the_reference_twins():
    """The plain-Python twins (avc/reference.py) are for the tests and the benchmarks only."""
    graph = import_graph()
    assert "avc.reference" in graph
    offenders = sorted(f"{m} imports avc.reference" for m, targets in graph.items()
                       if m.split(".")[0] in ("avc", "plant", "controllers") and "avc.reference" in targets)
    assert not offenders, offenders
    assert any("avc.reference" in t for m, t in graph.items() if m.startswith("benchmarks")), \
        "the benchmarks' answer checks use the twins (the check itself must see their imports)"
