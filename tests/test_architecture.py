"""The layering, read from the source with ``ast``: what imports what.

- the package root holds no loose modules: every module lives in the folder of its layer;
- a layer imports only lower layers (:data:`FLOORS`) and itself, function-level imports
  included, and no two modules import each other, directly or through others;
- no module imports a private name (leading underscore) of another module;
- the configs, the registries and the training-free representations need no PyTorch:
  the modules they import when loaded (module level, transitively, package ``__init__``
  files included) import no ``torch``;
- the search and representation name lists have one home each, their registry;
- the tests mirror the layers: ``tests/<layer>/test_*.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lookaround.match.registry import SEARCHES
from lookaround.represent.registry import REPRESENTATIONS

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "lookaround"
FLOORS = {
    "core": 0,
    "data": 1,
    "match": 1,
    "evaluate": 2,
    "represent": 2,
    "sim": 2,
    "online": 3,
    "report": 3,
    "experiment": 4,
    "app": 5,
}
"""The layers, lowest first: a layer may import the layers of lower floors only."""
REGISTRIES = ("lookaround.match.registry", "lookaround.represent.registry")


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` names (relative imports resolved)."""
    if node.level == 0:
        return node.module or ""
    is_package = MODULES[module].name == "__init__.py"
    base = module.split(".")[: len(module.split(".")) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def runs_on_import(statement: ast.stmt) -> bool:
    """False for function and class bodies and ``if TYPE_CHECKING:`` blocks."""
    if isinstance(statement, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return False
    if isinstance(statement, ast.If):
        test = statement.test
        name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
        return name != "TYPE_CHECKING"
    return True


def imports(module: str, top_level_only: bool = False) -> list[tuple[str, str | None, int]]:
    """``(module imported, name imported or None, line)`` of every import in ``module``."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    nodes = list(ast.walk(tree))
    if top_level_only:  # what runs on import: module level, in if/try blocks too
        nodes = [n for s in tree.body if runs_on_import(s) for n in ast.walk(s)]
    found = []
    for node in nodes:
        if isinstance(node, ast.Import):
            found += [(alias.name, None, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = resolve(module, node)
            found += [(target, alias.name, node.lineno) for alias in node.names]
    return found


def test_the_source_tree_is_found():
    assert {
        "lookaround.match.search",
        "lookaround.represent.registry",
        "lookaround.app.cli",
    } <= set(MODULES)


def test_no_module_imports_a_private_name():
    offences = []
    for module in MODULES:
        for target, name, line in imports(module):
            private_module = any(
                part.startswith("_") and not part.startswith("__") for part in target.split(".")
            )
            private_name = name is not None and name.startswith("_") and not name.startswith("__")
            if target.startswith("lookaround") and (private_module or private_name):
                offences.append(f"{module}:{line} imports {target}.{name}")
    assert offences == []


def layer(module: str) -> str:
    """The layer (the first folder below ``lookaround``) of a module; ``""`` for the root."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def lookaround_imports(module: str) -> set[str]:
    """The lookaround modules ``module`` imports anywhere (functions included): for
    ``from package import name`` the submodule ``package.name`` when there is one, else the
    package; a package that holds ``module`` is never counted (it is loaded already)."""
    found = set()
    for target, name, _ in imports(module):
        full = f"{target}.{name}" if name else target
        imported = full if full in MODULES else target
        if imported in MODULES and not (module + ".").startswith(imported + "."):
            found.add(imported)
    return found


def test_the_package_root_holds_no_loose_modules():
    loose = {m for m, path in MODULES.items() if m.count(".") == 1 and path.name != "__init__.py"}
    assert loose == {"lookaround.__main__"}
    assert {layer(m) for m in MODULES} == set(FLOORS) | {"", "__main__"}


@pytest.mark.parametrize("name", sorted(FLOORS, key=FLOORS.get))
def test_a_layer_imports_only_lower_layers(name):
    offences = []
    for module in MODULES:
        if layer(module) == name:
            for target in lookaround_imports(module):
                other = layer(target)
                if other != name and not (other in FLOORS and FLOORS[other] < FLOORS[name]):
                    offences.append(f"{module} imports {target}")
    assert offences == []


def test_no_import_cycle():
    graph = {m: lookaround_imports(m) for m in MODULES}
    cycles = []
    done: set[str] = set()
    for start in graph:  # depth-first search from every module; a back edge is a cycle
        path: list[str] = []
        on_path: set[str] = set()
        stack = [(start, iter(sorted(graph[start])))]
        if start in done:
            continue
        path.append(start)
        on_path.add(start)
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                on_path.discard(node)
                done.add(node)
            elif child in on_path:
                cycles.append(" -> ".join(path[path.index(child) :] + [child]))
            elif child not in done:
                stack.append((child, iter(sorted(graph[child]))))
                path.append(child)
                on_path.add(child)
    assert cycles == []


def loaded_with(module: str) -> set[str]:
    """Every module (in lookaround or outside) loaded by ``import module``."""
    seen: set[str] = set()
    outside: set[str] = set()
    todo = [module]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        parts = current.split(".")
        todo += [
            ".".join(parts[:i]) for i in range(1, len(parts)) if ".".join(parts[:i]) in MODULES
        ]
        for target, name, _ in imports(current, top_level_only=True):
            full = f"{target}.{name}" if name else None
            if full in MODULES:
                todo.append(full)
            if target in MODULES:
                todo.append(target)
            elif not target.startswith("lookaround"):
                outside.add(target.split(".")[0])
    return seen | outside


@pytest.mark.parametrize(
    "module",
    [
        "lookaround.represent.raw",
        "lookaround.represent.training_free",
        "lookaround.represent.registry",
        "lookaround.represent.config",
        "lookaround.match.registry",
        "lookaround.experiment.config",
    ],
)
def test_torch_free_modules_load_no_torch(module):
    assert module in MODULES
    assert "torch" not in loaded_with(module)


def name_lists(names: set[str]) -> list[str]:
    """Places outside the registries whose literal list, tuple, set or dict holds two or
    more of ``names``."""
    found = []
    for module, path in MODULES.items():
        if module in REGISTRIES:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            elements = []
            if isinstance(node, (ast.List, ast.Tuple, ast.Set)):
                elements = node.elts
            elif isinstance(node, ast.Dict):
                elements = [k for k in node.keys if k is not None]
            values = {e.value for e in elements if isinstance(e, ast.Constant)}
            if len(values & names) >= 2:
                found.append(f"{module}:{node.lineno}")
    return found


@pytest.mark.parametrize("kind", ["searches", "representations"])
def test_name_lists_have_one_home(kind):
    names = set(SEARCHES) if kind == "searches" else set(REPRESENTATIONS)
    assert name_lists(names) == []


def test_the_import_reading_sees_torch_where_it_is():
    assert "torch" in loaded_with("lookaround.represent.models")
    assert "torch" in loaded_with("lookaround.represent.vgg")


def test_the_tests_mirror_the_layers():
    tests = Path(__file__).resolve().parent
    folders = {p.name for p in tests.iterdir() if p.is_dir() and not p.name.startswith((".", "_"))}
    assert folders == set(FLOORS)
    assert [p.name for p in tests.glob("test_*.py")] == [Path(__file__).name]
