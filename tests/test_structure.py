"""The package's shape, read statically (ast, nothing imported): imports run
one way (no cycles between planner's modules), each binding is imported by
one module, and modules and functions stay short.

Each known exception belongs to another piece of work and is listed here so
the list can only shrink: a listed exception that no longer occurs fails too.
"""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "planner"

#: Lines a function may have, its docstring not counted.
MAX_FUNCTION_LINES = 80

#: Functions over the limit whose split belongs to another change:
#: (module, qualified name). Remove an entry once it is split.
LONG_FUNCTIONS: set[tuple[str, str]] = set()

#: Lines a module may have, docstrings and comments included.
MAX_MODULE_LINES = 800

#: Modules over the limit whose split belongs to another change. Remove an
#: entry once it is split.
LONG_MODULES: set[str] = set()

#: Each compiled binding or heavy library, and the one place allowed to
#: import it (a package: any of its modules), so a binding change touches it alone.
BINDINGS = {
    "ompl": "planner.coordination.search",
    "fcl": "planner.coordination.collision",
    "matplotlib": "planner.render",
}

#: Import cycles held together by imports inside functions, owned elsewhere
#: (the modules of each cycle). Remove an entry once it is broken.
CYCLES: set[frozenset[str]] = set()

#: Modules that still import planner modules inside functions, left to
#: another change (none left). Remove an entry once its imports sit at
#: module level.
HIDDEN_IMPORTS: set[str] = set()

#: The only modules that import by name at run time (importlib), for start-up:
#: the package's public names on first use (PEP 562), the CLI's command module
#: once the arguments parse, the warm-up's stacks before a stage's clock.
DEFERRED_BY_DESIGN = {"planner", "planner.cli", "planner.warmup"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


MODULES = _modules()


@lru_cache(maxsize=None)
def _tree(module: str) -> ast.Module:
    return ast.parse(MODULES[module].read_text(encoding="utf-8"))


def _targets(module: str, node: ast.Import | ast.ImportFrom, is_package: bool) -> list[str]:
    """The planner modules ``node`` (in ``module``) imports."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in MODULES]
    if node.level:
        base = module.split(".")[:len(module.split(".")) - node.level + is_package]
        base_name = ".".join(base + ([node.module] if node.module else []))
    else:
        base_name = node.module or ""
    found = []
    for alias in node.names:
        name = f"{base_name}.{alias.name}"
        found.append(name if name in MODULES else base_name)
    return [t for t in found if t in MODULES]


def _graph(top_level_only: bool) -> dict[str, set[str]]:
    graph = {}
    for module, path in MODULES.items():
        tree = _tree(module)
        nodes = tree.body if top_level_only else ast.walk(tree)
        graph[module] = {t for n in nodes if isinstance(n, (ast.Import, ast.ImportFrom))
                         for t in _targets(module, n, path.name == "__init__.py") if t != module}
    return graph


def _cycles(graph: dict[str, set[str]]) -> set[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: set[frozenset[str]] = set()

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.add(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == {frozenset("abc")}
    assert _cycles({"a": {"b"}, "b": set()}) == set()


def test_the_graph_sees_relative_imports():
    graph = _graph(top_level_only=True)
    assert "planner.optimal" in graph["planner.pipeline"]  # from .optimal import ...
    assert "planner.budget" in graph["planner.fallback.sweep"]  # from .. import budget as split
    assert "planner.control.plan" in graph["planner.fallback.sweep"]  # from ..control.plan import


def test_no_import_cycle_between_modules_at_import_time():
    assert _cycles(_graph(top_level_only=True)) == set()


def test_no_import_cycle_even_through_imports_inside_functions():
    found = _cycles(_graph(top_level_only=False))
    assert found - CYCLES == set(), "new import cycles"
    assert CYCLES - found == set(), "broken cycles still listed as known: remove them from CYCLES"


def test_the_optimal_stage_sits_below_the_fallbacks():
    graph = _graph(top_level_only=False)

    def reaches(a: str, b: str) -> bool:
        seen, todo = set(), [a]
        while todo:
            v = todo.pop()
            if v == b:
                return True
            if v not in seen:
                seen.add(v)
                todo.extend(graph[v])
        return False

    fallbacks = [m for m in MODULES if m.startswith("planner.fallback.")]
    assert not any(reaches("planner.optimal", m) for m in fallbacks)
    assert not any(reaches(m, "planner.pipeline") for m in fallbacks)
    assert reaches("planner.fallback.sweep", "planner.optimal")


def _is_type_checking(node: ast.AST) -> bool:
    """``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``): imports for the types alone."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _is_import_call(node: ast.AST, names: set[str]) -> bool:
    """``importlib.import_module(...)``, or a call of one of ``names`` (what
    ``import_module`` and ``__import__`` are bound to)."""
    if not isinstance(node, ast.Call):
        return False
    if isinstance(node.func, ast.Attribute):
        return node.func.attr == "import_module"
    return isinstance(node.func, ast.Name) and node.func.id in names


def _imports_in_functions(module: str, tree: ast.AST | None = None) -> tuple[list, list]:
    """(the planner modules imported inside a function of ``module``, as
    ``(line, target)``; the lines of its run-time imports by name), skipping
    ``if TYPE_CHECKING:`` blocks."""
    is_package = MODULES[module].name == "__init__.py"
    tree = _tree(module) if tree is None else tree
    names = {"__import__"} | {alias.asname or alias.name for node in ast.walk(tree)
                              if isinstance(node, ast.ImportFrom) and node.module == "importlib"
                              for alias in node.names if alias.name == "import_module"}
    found: list = []
    by_name: list = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if _is_type_checking(child):
                for other in child.orelse:  # type: ignore[attr-defined]
                    visit_one(other, in_function)
                continue
            visit_one(child, in_function)

    def visit_one(node: ast.AST, in_function: bool) -> None:
        if in_function and isinstance(node, (ast.Import, ast.ImportFrom)):
            found.extend((node.lineno, t) for t in _targets(module, node, is_package))
        if in_function and _is_import_call(node, names):
            by_name.append(node.lineno)  # type: ignore[attr-defined]
        if _is_type_checking(node):
            for other in node.orelse:  # type: ignore[attr-defined]
                visit_one(other, in_function)
            return
        visit(node, in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                     ast.Lambda)))

    visit(tree, False)
    return found, by_name


def test_the_hidden_import_finder_finds_them():
    tree = ast.parse("from .budget import Budget\n"
                     "from importlib import import_module as load\n"
                     "def f():\n"
                     "    import numpy\n"
                     "    from .certificate import certify\n"
                     "    if TYPE_CHECKING:\n"
                     "        from .result import Plan\n"
                     "    else:\n"
                     "        from . import deadline\n"
                     "    return load('planner.render'), importlib.import_module('planner.batch')\n"
                     "g = lambda: __import__('planner.batch')\n"
                     "load('planner.budget')\n")
    found, by_name = _imports_in_functions("planner.pipeline", tree)
    assert found == [(5, "planner.certificate"), (9, "planner.deadline")]
    assert by_name == [10, 10, 11]  # not the call at module level


def test_no_planner_import_inside_a_function():
    found = {m: lines for m in MODULES if (lines := _imports_in_functions(m)[0])}
    new = {m: lines for m, lines in found.items() if m not in HIDDEN_IMPORTS}
    assert new == {}, "imports of planner modules inside functions: import them at module level"
    assert HIDDEN_IMPORTS - set(found) == set(), "fixed modules still listed: remove them"


def test_imports_by_name_only_where_deferred_by_design():
    found = {m: lines for m in MODULES if (lines := _imports_in_functions(m)[1])}
    assert set(found) == DEFERRED_BY_DESIGN
    assert len(found["planner.cli"]) == 1  # the command's module, after parsing


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    lines = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        lines -= first.end_lineno - first.lineno + 1
    return lines


def _functions(node: ast.AST, prefix: str = ""):
    """(qualified name, node) of every function below ``node``, methods and
    nested functions too."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = f"{prefix}{child.name}"
            if not isinstance(child, ast.ClassDef):
                yield name, child
            yield from _functions(child, f"{name}.")
        else:
            yield from _functions(child, prefix)


def _long_functions(limit: int) -> dict[tuple[str, str], int]:
    return {(module, name): _code_lines(node) for module in MODULES
            for name, node in _functions(_tree(module)) if _code_lines(node) > limit}


def test_the_length_counter_counts_code_not_docstrings():
    tree = ast.parse('def f():\n    """Doc\n\n    more.\n    """\n    a = 1\n    return a\n')
    assert _code_lines(tree.body[0]) == 3


@pytest.mark.parametrize("limit", [MAX_FUNCTION_LINES])
def test_no_function_over_the_limit(limit):
    found = _long_functions(limit)
    new = {k: v for k, v in found.items() if k not in LONG_FUNCTIONS}
    assert new == {}, f"functions over {limit} lines (split them along their seams)"
    assert LONG_FUNCTIONS - set(found) == set(), "split functions still listed: remove them"


def _module_lines(module: str) -> int:
    return len(MODULES[module].read_text(encoding="utf-8").splitlines())


@pytest.mark.parametrize("limit", [MAX_MODULE_LINES])
def test_no_module_over_the_limit(limit):
    found = {m: n for m in MODULES if (n := _module_lines(m)) > limit}
    new = {m: n for m, n in found.items() if m not in LONG_MODULES}
    assert new == {}, f"modules over {limit} lines (split them by concept)"
    assert LONG_MODULES - set(found) == set(), "split modules still listed: remove them"


def _imported_roots(module: str) -> set[str]:
    """The top-level names of what ``module`` imports, from anywhere in it."""
    roots = set()
    for node in ast.walk(_tree(module)):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("binding", sorted(BINDINGS))
def test_one_place_imports_each_binding(binding):
    owner = BINDINGS[binding]
    users = {m for m in MODULES if binding in _imported_roots(m)}
    assert users, f"nothing imports {binding}: update BINDINGS"
    assert {m for m in users if m != owner and not m.startswith(owner + ".")} == set()
