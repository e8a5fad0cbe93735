"""The package's layout: no import circle, no oversized class.

Only module-level imports count (an import inside a function runs late, on
purpose, and is how a lower module reaches a higher one when it must).
"""

import ast
from pathlib import Path

#: The package's sources, read as text (a circle may not fail an import).
ROOT = Path(__file__).resolve().parents[2] / "gmdh_sklearn"


def _module_name(path):
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path, name):
    """Package modules ``path`` (module ``name``) imports at module level."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            target = f"{base}.{node.module}" if node.module else base
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(
                a.name for a in node.names if a.name.startswith("gmdh_sklearn")
            )
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
            "gmdh_sklearn"
        ):
            found.add(node.module)
    return found


def test_no_import_circle():
    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph = {m: {t for t in _imports(p, m) if t in modules and t != m}
             for m, p in modules.items()}
    # a package's __init__ importing its own submodules is not a circle with them
    for m in graph:
        graph[m] = {t for t in graph[m] if not t.startswith(m + ".")}
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                raise AssertionError(" -> ".join([*stack[stack.index(t):], t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert len(modules) > 40  # the walk saw the package


#: Longest class outside the neuron kinds, in lines (decorators included):
#: a class that outgrows it should hand a part to a module function or a
#: part object.
MAX_CLASS_LINES = 400


def test_classes_outside_the_neuron_kinds_stay_small():
    long = {}
    for path in ROOT.rglob("*.py"):
        if "_neurons" in path.parts:
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef):
                lines = node.end_lineno - node.lineno + 1 + len(node.decorator_list)
                if lines > MAX_CLASS_LINES:
                    long[f"{_module_name(path)}.{node.name}"] = lines
    assert long == {}
