"""The package layout keeps its rules: layers without import cycles, few flat modules, small
modules, and every limit written once (docs/architecture.md)."""

from __future__ import annotations

import ast
import collections
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tentacle_sim"
MAX_FLAT_MODULES = 12
MAX_MODULE_LINES = 550
WHOLE_KERNELS = {"homogenization/fe.py"}  # the FE kernel may stay whole


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(path: Path, module: str, known: set[str]) -> set[str]:
    """Package modules `module` imports anywhere (functions included, TYPE_CHECKING blocks not)."""
    tree = ast.parse(path.read_text())
    skip = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and _is_type_checking(node)
            for n in ast.walk(node)}
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n in known and n != module}
    return found


def test_no_import_cycles():
    modules = _modules()
    graph = {m: _imports(p, m, set(modules)) for m, p in modules.items()}
    # a package's __init__ re-exporting its own submodules is not a cycle through them
    graph = {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in graph.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack)
        stack.pop()
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_few_flat_modules():
    flat = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(flat) <= MAX_FLAT_MODULES, flat


def test_modules_are_small():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert set(long) - WHOLE_KERNELS == set(), long


def _validation_literals(path: Path):
    """(value, line) of the numbers in the tests of validation code: an ``if`` whose body raises,
    or a lambda handed to a check. Tolerances (|v| <= 1e-6) and small counts are not limits."""
    tree = ast.parse(path.read_text())
    tests = [n.test for n in ast.walk(tree)
             if isinstance(n, ast.If) and any(isinstance(s, ast.Raise) for s in n.body)]
    tests += [n.body for n in ast.walk(tree) if isinstance(n, ast.Lambda)]
    for test in tests:
        for node in ast.walk(test):
            if isinstance(node, ast.Compare):
                for c in (node.left, *node.comparators):
                    if isinstance(c, ast.UnaryOp) and isinstance(c.operand, ast.Constant):
                        c = c.operand
                    if isinstance(c, ast.Constant) and type(c.value) in (int, float):
                        v = c.value
                        if abs(v) > 1e-6 and not (isinstance(v, int) and abs(v) <= 4) and v != 0.5:
                            yield float(v), node.lineno


def test_every_limit_is_written_once():
    """The same bound typed in two places drifts apart (it did: a field-error bound of 1 on the
    command line and none in scenario files); name it once, on the object it constrains."""
    places = collections.defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        for value, line in _validation_literals(path):
            places[value].add(f"{path.relative_to(PACKAGE)}:{line}")
    twice = {v: sorted(p) for v, p in places.items() if len(p) > 1}
    assert not twice, f"literal bounds written more than once (name them once): {twice}"


def test_no_constant_defined_twice():
    """One public UPPER_CASE constant per name in the package (OBSTACLE_KINDS was defined twice)."""
    where = collections.defaultdict(list)
    for path in PACKAGE.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                name = node.targets[0].id
                if name.isupper() and not name.startswith("_"):
                    where[name].append(str(path.relative_to(PACKAGE)))
    assert {n: w for n, w in where.items() if len(w) > 1} == {}


def test_the_limit_check_can_fail(tmp_path):
    """The literal check itself finds a bound written twice."""
    src = tmp_path / "m.py"
    src.write_text("def f(x):\n    if x > 37.5:\n        raise ValueError\n    g = lambda v: v <= 37.5\n")
    assert [v for v, _ in _validation_literals(src)] == [37.5, 37.5]


LAYERS = [
    {"errors", "constants", "materials", "tomlio", "shipped", "threads", "figures", "lazy"},
    {"geometry", "native"},
    {"design", "homogenization", "anatomy"},
    {"magnetics"},
    {"chain"},
    {"statics"},
    {"scenario"},
    {"runs", "planning"},
    {"recorders"},
    {"commands", "cli", "__main__", "testing", "env"},
]
"""The package's folders bottom up (docs/architecture.md): a module imports only its own folder and
folders of lower layers. The package root (`tentacle_sim/__init__.py`, lazy re-exports) may import
anything."""


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None  # the package root
    found = [i for i, names in enumerate(LAYERS) if parts[1] in names]
    assert found, f"{module}: a folder docs/architecture.md and LAYERS do not place"
    return found[0]


def test_imports_only_run_down_the_layers():
    modules = _modules()
    upward = []
    for m, p in modules.items():
        own = _layer(m)
        if own is None:
            continue
        for dep in _imports(p, m, set(modules)):
            theirs = _layer(dep)
            if theirs is not None and theirs > own and dep.split(".")[1] != m.split(".")[1]:
                upward.append(f"{m} -> {dep}")
    assert not upward, "imports that run up the layers:\n" + "\n".join(sorted(upward))
