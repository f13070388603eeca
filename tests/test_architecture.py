"""The codebase's shape: one-way imports, a curated public API, one import path per public name."""

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pourbench"
# the public packages (eval's layers are internal: their __all__ is empty)
PUBLIC = ("pourbench.data", "pourbench.lab", "pourbench.methods", "pourbench.eval", "pourbench.sim",
          "pourbench.testing", "pourbench.units", "pourbench.cpu")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, source: str | None = None):
    """(line, imported module) for every import in ``path``, at any depth (inside functions too)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text() if source is None else source, str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node.lineno, target
            for alias in node.names:  # ``from . import _x`` imports a module too
                yield node.lineno, f"{target}.{alias.name}"


def _graph():
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for _, target in _imports(path):
            # importing a.b.c runs a.b's __init__ first (unless the importer is inside a.b)
            parts = target.split(".")
            for k in range(1, len(parts) + 1):
                dep = ".".join(parts[:k])
                if dep in modules and dep != name and not name.startswith(dep + "."):
                    deps.add(dep)
        graph[name] = deps
    # imports by name at run time: the lazy public names and the registry's built-ins
    from pourbench import methods

    graph["pourbench.methods"] |= {f"pourbench.methods{m}" for m in methods._LAZY.values()}
    graph["pourbench.methods._registry"] |= {t.partition(":")[0] for t in methods.BUILTINS.values()}
    return graph


def _cycles(graph):
    state, stack, cycles = {}, [], []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


def test_package_has_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_cycle_check_can_fail():
    # an import inside a function counts (a circle dodged that way is still a circle)
    found = {t for _, t in _imports(PACKAGE / "eval" / "report" / "_report.py",
                                    "def f():\n    from ..harness._jobs import x\n")}
    assert "pourbench.eval.harness._jobs" in found
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def _layer_violations(order, graph):
    bad = []
    for name, deps in graph.items():
        mine = [i for i, layer in enumerate(order) if name == layer or name.startswith(layer + ".")]
        if not mine:
            continue
        for dep in deps:
            theirs = [i for i, layer in enumerate(order) if dep == layer or dep.startswith(layer + ".")]
            if theirs and theirs[0] > mine[0]:
                bad.append(f"{name} imports {dep}")
    return bad


def test_eval_layers_point_one_way():
    """metrics <- records <- report <- harness inside eval; the card uses metrics only."""
    graph = {k: v for k, v in _graph().items() if k.startswith("pourbench.eval.")}
    order = ["pourbench.eval.metrics", "pourbench.eval.records", "pourbench.eval.report", "pourbench.eval.harness"]
    assert not _layer_violations(order, graph)
    card = {d for k, v in graph.items() if k.startswith("pourbench.eval.card") for d in v
            if d.startswith("pourbench.eval.") and not d.startswith("pourbench.eval.card")}
    card.discard("pourbench.eval._deprecated")  # the 0.6 names' shim, below every layer
    assert all(d.startswith("pourbench.eval.metrics") for d in card), card


def test_layers_point_one_way():
    """units <- sim <- data <- lab <- methods <- eval <- cli: no lower layer imports a higher one."""
    order = ["pourbench.units", "pourbench.sim", "pourbench.data", "pourbench.lab", "pourbench.methods",
             "pourbench.eval", "pourbench.cli"]
    bad = _layer_violations(order, _graph())
    assert not bad, bad


def _import_nodes(folder: str):
    """(path, node) for every import statement in the Python files of ``folder`` (builds left out)."""
    for path in sorted((ROOT / folder).rglob("*.py")):
        if "build" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                yield path, node


def _from_imports(folder: str):
    """(where, module, name) for every ``from pourbench... import name`` in ``folder``."""
    for path, node in _import_nodes(folder):
        if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "pourbench":
            for alias in node.names:
                yield f"{path.relative_to(ROOT)}:{node.lineno}", node.module, alias.name


def _private(module: str) -> bool:
    # __version__ and other dunders are public by convention
    return any(p.startswith("_") and not p.endswith("__") for p in module.split("."))


def _is_submodule(mod, name: str) -> bool:
    return hasattr(mod, "__path__") and importlib.util.find_spec(f"{mod.__name__}.{name}") is not None


def _public_home(name: str, obj) -> str | None:
    """The public package whose ``__all__`` lists ``name`` as ``obj``, if any."""
    for package in PUBLIC:
        mod = importlib.import_module(package)
        if name in mod.__all__ and getattr(mod, name) is obj:
            return package
    return None


def test_the_example_plugin_uses_only_public_names():
    """A plugin author's code, as a newcomer would write it: nothing private."""
    offenders = [f"{where} imports {module}.{name}" for where, module, name in _from_imports("examples")
                 if _private(f"{module}.{name}")]
    offenders += [f"{path.relative_to(ROOT)}:{node.lineno} imports {a.name}"
                  for path, node in _import_nodes("examples") if isinstance(node, ast.Import)
                  for a in node.names if a.name.startswith("pourbench") and _private(a.name)]
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize("folder", ["tests", "benchmarks"])
def test_tests_and_benchmarks_import_each_name_from_its_one_path(folder):
    """Tests and benchmarks may import private modules (as scikit-learn's tests do), but a
    public name comes from its public path, and a public path gives only what its
    ``__all__`` lists (never a name kept there for one release, or one it merely imports)."""
    offenders = []
    for where, module, name in _from_imports(folder):
        mod = importlib.import_module(module)
        if name == "*" or name.startswith("__") or _is_submodule(mod, name):
            continue
        if not _private(module):
            if name not in getattr(mod, "__all__", ()):
                offenders.append(f"{where}: {module}.{name} is not in {module}.__all__")
            continue
        home = _public_home(name, getattr(mod, name, None))
        if home is not None:
            offenders.append(f"{where}: {name} is public: import it from {home}, not {module}")
    assert not offenders, "\n".join(offenders)


def test_the_import_path_check_can_fail():
    registry = importlib.import_module("pourbench.methods._registry")
    assert _public_home("get_method", registry.get_method) == "pourbench.methods"
    assert _public_home("_plugin_entries", registry._plugin_entries) is None
    assert _private("pourbench.eval.metrics._dtw") and not _private("pourbench.__version__")


@pytest.mark.parametrize("package", PUBLIC)
def test_public_api_is_curated_and_resolves(package):
    mod = importlib.import_module(package)
    names = mod.__all__
    assert len(names) == len(set(names)), "duplicates in __all__"
    for name in names:
        assert not name.startswith("_")
        assert getattr(mod, name) is not None


def test_every_builtin_generator_class_is_public():
    from pourbench import methods

    for name, target in methods.BUILTINS.items():
        cls_name = target.rpartition(":")[2]
        assert cls_name in methods.__all__, f"{name}: {cls_name} not in pourbench.methods.__all__"
        assert getattr(methods, cls_name) is methods.get_method_class(name)


def test_no_module_is_over_400_lines():
    """A module a newcomer reads in one sitting; one that grows past it is split along a seam."""
    long = {p.relative_to(ROOT).as_posix(): n for p in sorted(PACKAGE.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, f"modules over 400 lines: {long}"


def test_no_test_like_names_in_the_package():
    """pytest would collect a ``test_*`` function imported into a test module."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name.lower().startswith("test"):
                offenders.append(f"{path.relative_to(ROOT)}: {node.name}")
    assert not offenders, offenders


@pytest.mark.parametrize("folder", ["tests", "benchmarks", "examples"])
def test_every_name_imported_from_pourbench_exists(folder):
    """A name moved or removed in the package breaks no benchmark or example silently."""
    missing = []
    for path, node in _import_nodes(folder):
        if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "pourbench":
            mod = importlib.import_module(node.module)
            for alias in node.names:
                if alias.name != "*" and not hasattr(mod, alias.name):
                    try:
                        importlib.import_module(f"{node.module}.{alias.name}")
                    except ImportError:
                        missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.module}.{alias.name}")
    assert not missing, "\n".join(missing)


def _design_map(text: str) -> dict:
    """The module map of docs/design.md section 2.1: package -> its text (the entry and its
    continuation lines), from the fenced block."""
    block = text.split("### 2.1", 1)[1].split("```", 2)[1]
    entries, current = {}, None
    for line in block.splitlines()[2:]:  # after "pourbench/"
        stripped = line.strip()
        head = line[:17].strip()
        if line.startswith("  ") and head and not line.startswith(" " * 17):
            current = head.rstrip("/")
            entries[current] = line[17:]
        elif current is not None:
            entries[current] += " " + stripped
    return entries


def _arrows(entries: dict) -> list[tuple[str, str]]:
    """Every (imported, importer) pair the map's ``a <- b`` arrows claim, as module names:
    ``a, b <- c`` claims that ``c`` imports ``a`` and ``b``; descriptions in parentheses
    and words that are not module names are left out; chains are separated by ``;``."""
    import re

    package_of = {"sim": "pourbench.sim", "data": "pourbench.data", "lab": "pourbench.lab",
                  "methods": "pourbench.methods", "metrics": "pourbench.eval.metrics",
                  "records": "pourbench.eval.records", "report": "pourbench.eval.report",
                  "harness": "pourbench.eval.harness", "card": "pourbench.eval.card", "cli": "pourbench.cli",
                  "testing": "pourbench.testing"}
    pairs = []
    for package, text in entries.items():
        if package not in package_of:
            continue
        while re.search(r"\([^()]*\)", text):
            text = re.sub(r"\([^()]*\)", "", text)
        for chain in text.split(";"):
            groups = [[f"{package_of[package]}.{w}" for w in re.findall(r"(?<![\w/])(_[a-z0-9_]+)(?![\w/])", g)]
                      for g in chain.split("<-")]
            for left, right in zip(groups, groups[1:]):
                pairs += [(a, b) for a in left for b in right]
    return pairs


def test_every_arrow_of_the_design_map_is_an_import():
    """docs/design.md's module map: each ``a <- b`` is an import of ``a`` by ``b`` (counting
    imports inside functions), so the map cannot claim a dependency the code lacks."""
    graph = _graph()
    arrows = _arrows(_design_map((ROOT / "docs" / "design.md").read_text()))
    assert len(arrows) >= 30
    unknown = sorted({m for pair in arrows for m in pair if m not in graph})
    assert not unknown, f"the map names modules that do not exist: {unknown}"
    false = [f"{a} <- {b}" for a, b in arrows if a not in graph[b]]
    assert not false, "arrows of docs/design.md 2.1 that are not imports:\n" + "\n".join(false)


def test_the_arrow_check_can_fail():
    entries = _design_map("### 2.1\n```\npourbench/\n  sim/           _env (x, y) <- _geometry\n```\n")
    assert _arrows(entries) == [("pourbench.sim._env", "pourbench.sim._geometry")]
    assert "pourbench.sim._env" not in _graph()["pourbench.sim._geometry"]  # so the test above would fail on it
