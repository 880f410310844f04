"""The layers of railstoch (docs/architecture.md): its modules import each other in one direction.

The import graph is read from the source with ``ast``: every ``import`` and ``from … import``
executed when a module is imported (module and class bodies, including ``if``/``try`` blocks;
not function bodies, which run later). A cycle in that graph is a module pair that can only be
imported in one order, and a sign that a job is split across the wrong seam.
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "railstoch"


def module_names():
    names = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


MODULES = module_names()


def _import_time_nodes(body):
    """The import statements that run when the module itself is imported."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        else:
            for field in ("body", "orelse", "finalbody", "handlers"):
                yield from _import_time_nodes(getattr(node, field, []) or [])


def _targets(module, node):
    """The railstoch modules an import statement of ``module`` loads."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name in MODULES]
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    if node.level:
        base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module
    found = []
    for alias in node.names:  # `from . import study` loads the module railstoch.study
        full = f"{target}.{alias.name}"
        found.append(full if full in MODULES else target)
    return [name for name in found if name in MODULES]


@functools.cache
def import_graph():
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        graph[module] = {t for node in _import_time_nodes(tree.body) for t in _targets(module, node) if t != module}
    return graph


def find_cycle(graph):
    """One cycle of ``graph`` as a list of modules (first == last), or ``None``."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_the_graph_reader_sees_the_imports_it_is_meant_to():
    # guards the test below against a reader that finds nothing (and so no cycle)
    graph = import_graph()
    assert len(graph) > 40
    assert "railstoch.covariance" in graph["railstoch.analysis"]  # from .covariance import …
    assert "railstoch._batched" in graph["railstoch._study_engine"] or "railstoch._batched" in graph["railstoch.study"]
    assert "railstoch.cli._common" in graph["railstoch.cli.analyze"]  # relative import inside the cli package
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_modules_import_each_other_without_a_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


DOC = PACKAGE.parent / "docs" / "architecture.md"
IDENTIFIER = re.compile(r"^[A-Za-z_]\w*$")


def documented_layers():
    """{module: layer} from the diagram of docs/architecture.md (``cli`` is the cli package)."""
    text = DOC.read_text(encoding="utf-8")
    block = text.split("```text", 1)[1].split("```", 1)[0]
    layers, current = {}, None
    for line in block.splitlines():
        head = re.match(r"^L(\d+)\s+(.*)$", line)
        if head:
            current, rest = int(head.group(1)), head.group(2)
        elif line.startswith("    ") and current is not None:
            rest = line.strip()
        else:
            continue
        names = re.split(r"\s{2,}", rest.strip())[0].split(" · ")
        if all(IDENTIFIER.match(name) for name in names):
            for name in names:
                assert name not in layers, f"{name} is in two layers of the diagram"
                layers[name] = current
    return layers


def layer_of(module, layers):
    if module == "railstoch.cli" or module.startswith("railstoch.cli."):
        return layers["cli"]
    return layers[module.removeprefix("railstoch.") or "railstoch"]


def test_the_diagram_places_every_module_in_one_layer():
    layers = documented_layers()
    modules = {m.removeprefix("railstoch.") or "railstoch" for m in MODULES if not m.startswith("railstoch.cli")}
    assert modules | {"cli"} == set(layers), "docs/architecture.md: the diagram and the package differ"


def test_every_import_goes_to_the_same_or_a_lower_layer_of_the_diagram():
    layers = documented_layers()
    upward = [f"{m} (L{layer_of(m, layers)}) imports {t} (L{layer_of(t, layers)})"
              for m, targets in import_graph().items() for t in targets
              if layer_of(t, layers) > layer_of(m, layers)]
    assert upward == [], "imports against the layers of docs/architecture.md: " + "; ".join(upward)


# -- imports inside functions ----------------------------------------------------------------------

def _function_imports(body, function=None):
    """(import node, name of the enclosing function) of every import inside a function body."""
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield from _function_imports(node.body, node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            if function is not None:
                yield node, function
        else:
            for child in ast.iter_child_nodes(node):
                yield from _function_imports([child], function)


@functools.cache
def in_function_imports():
    """``{(module, target): function}`` for every railstoch module imported inside a function."""
    found = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node, function in _function_imports(tree.body):
            for target in _targets(module, node):
                found[(module, target)] = function
    return found


#: The in-function imports of railstoch modules that stay, each because the target imports the
#: importing module back (a true cycle, as python-control imports lazily only for those):
IN_FUNCTION_IMPORTS = {
    # the one check of every public function taking a scenario needs the class; scenario imports
    # _validate (directly, and through the parameter classes)
    ("railstoch._validate", "railstoch.scenario"): "scenario_argument",
    # the bogie commands reuse the table of analyze and the limits of simulate, which hand a
    # [bogie] scenario over to them
    ("railstoch.cli.analyze", "railstoch.cli._bogie"): "run",
    ("railstoch.cli.simulate", "railstoch.cli._bogie"): "run",
}


def _reachable(graph, start):
    seen, todo = set(), [start]
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_the_function_import_reader_sees_the_imports_it_is_meant_to():
    tree = ast.parse("import os\ndef f():\n    from . import a\n    if x:\n        import b\n"
                     "class C:\n    def g(self):\n        from .c import d\n")
    assert [(type(n).__name__, f) for n, f in _function_imports(tree.body)] == [
        ("ImportFrom", "f"), ("Import", "f"), ("ImportFrom", "g")]


def test_no_railstoch_module_is_imported_inside_a_function_except_to_break_a_cycle():
    found = in_function_imports()
    unlisted = [f"{m}.{f}() imports {t}" for (m, t), f in found.items() if (m, t) not in IN_FUNCTION_IMPORTS]
    assert unlisted == [], ("import at the top of the module (or, for a true cycle, list it in "
                            "IN_FUNCTION_IMPORTS with the reason): " + "; ".join(unlisted))
    stale = [pair for pair in IN_FUNCTION_IMPORTS if pair not in found]
    assert stale == [], f"IN_FUNCTION_IMPORTS lists imports that are gone: {stale}"
    graph = import_graph()
    for (module, target), function in IN_FUNCTION_IMPORTS.items():
        assert found[(module, target)] == function
        # a true cycle: at import time the target reaches the module that imports it lazily
        assert module in _reachable(graph, target), f"{module} -> {target} breaks no cycle: import it at the top"
