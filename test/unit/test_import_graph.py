"""The packages' import graph, read from the source (every import, also those inside
functions): no module imports another module's private name (`from m import _x`), and no
modules import each other in a circle."""

import ast
import pathlib

import pytest

SRC = pathlib.Path(__file__).resolve().parents[2] / "src"
PACKAGES = ("torque_control", "torque_control_sim", "torque_control_runs", "torque_control_ros")


def _modules() -> dict:
    out = {}
    for package in PACKAGES:
        for path in (SRC / package / package).rglob("*.py"):
            parts = path.relative_to(SRC / package).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _imports(name: str, path: pathlib.Path):
    """(imported module, imported name or None, line) of every import in the file."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                if submodule in MODULES:  # a module, not a name in one
                    yield submodule, None, node.lineno
                else:
                    yield base, alias.name, node.lineno


def test_the_graph_is_read():
    assert "torque_control_runs.offline_replay" in MODULES
    edges = {m for m, _, _ in _imports("torque_control_runs.offline_replay",
                                       MODULES["torque_control_runs.offline_replay"])}
    assert {"torque_control_runs.replay_recording", "torque_control.controller"} <= edges


def test_no_module_imports_another_modules_private_names():
    found = [f"{path.relative_to(SRC)}:{line}: {name} from {module}"
             for importer, path in MODULES.items()
             for module, name, line in _imports(importer, path)
             if name is not None and name.startswith("_") and module in MODULES]
    assert not found, found


def _circles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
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
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("graph, circles", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": set()}, []),
])
def test_circles_are_found(graph, circles):
    assert _circles(graph) == circles


def test_no_import_circle():
    graph = {name: {m for m, _, _ in _imports(name, path) if m in MODULES and m != name}
             for name, path in MODULES.items()}
    # a package's __init__ importing its own modules is no circle
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    assert not _circles(graph), _circles(graph)
