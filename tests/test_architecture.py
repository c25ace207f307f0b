"""The layering, read from the source with ``ast``: what imports what.

- no module imports a private name (leading underscore) of another module;
- the ground floors (``data/``, ``io.py``, ``match/``) import nothing of ``report/``,
  ``online/``, ``experiment/`` or ``represent/``, not even inside a function;
- ``lookaround.represent.raw``, ``lookaround.represent.training_free`` and
  ``lookaround.registry`` need no PyTorch: the modules they import when loaded (module
  level, transitively, package ``__init__`` files included) import no ``torch``;
- the search and representation name lists have one home, ``registry.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lookaround.registry import REPRESENTATIONS, SEARCHES

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "lookaround"
GROUND_FLOORS = ("lookaround.data", "lookaround.io", "lookaround.match")
UPPER_FLOORS = (
    "lookaround.report",
    "lookaround.online",
    "lookaround.experiment",
    "lookaround.represent",
)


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
    assert {"lookaround.match.search", "lookaround.registry", "lookaround.cli"} <= set(MODULES)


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


@pytest.mark.parametrize("floor", GROUND_FLOORS)
def test_ground_floors_import_no_upper_floor(floor):
    offences = []
    for module in MODULES:
        if within(module, (floor,)):
            for target, name, line in imports(module):
                full = f"{target}.{name}" if name else target
                if within(target, UPPER_FLOORS) or within(full, UPPER_FLOORS):
                    offences.append(f"{module}:{line} imports {full}")
    assert offences == []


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
    ["lookaround.represent.raw", "lookaround.represent.training_free", "lookaround.registry"],
)
def test_torch_free_modules_load_no_torch(module):
    assert module in MODULES
    assert "torch" not in loaded_with(module)


def name_lists(names: set[str]) -> list[str]:
    """Places outside registry.py whose literal list, tuple, set or dict holds two or more
    of ``names``."""
    found = []
    for module, path in MODULES.items():
        if module == "lookaround.registry":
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
