"""The architecture's promises: data flows one way, no module imports in a circle, the wheel stands alone."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("spacemanip", "gain_design")  # the repository's source folders
# The name each folder installs under (pyproject.toml's package-dir): the gain design is spacemanip.gain_design.
INSTALLED = {"spacemanip": "spacemanip", "gain_design": "spacemanip.gain_design"}


def _modules() -> dict[str, Path]:
    """Every module of the project by the name it is imported as, and its file."""
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = (INSTALLED[pkg], *path.relative_to(ROOT / pkg).with_suffix("").parts)
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _folder(path: Path) -> str:
    """The repository's source folder (a package of PACKAGES) that holds ``path``."""
    return path.relative_to(ROOT).parts[0]


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The project's modules that ``path`` imports, anywhere in it (inside functions too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found.update(n for n in names if n in modules)
    return found


def test_no_module_imports_in_a_circle():
    modules = _modules()
    graph = {m: _imports(p, modules) - {m} for m, p in modules.items()}
    # A package's __init__ re-exports its modules: an edge into a package is an edge into its __init__ only.
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in graph[m]:
            if state.get(n) == 1 and not m.startswith(n + "."):
                cycle = [*path[path.index(n) :], n]
                pytest.fail(f"import cycle: {' → '.join(cycle)}")
            if n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_no_package_imports_in_a_circle():
    """The module test's graph, folded onto the repository's packages: the gain design imports the run time, and
    nothing of the run time (its command line included) imports the gain design back; ``tune`` joins the command
    line through an entry point (``spacemanip.cli.COMMANDS``)."""
    modules = _modules()
    edges: dict[tuple[str, str], str] = {}
    for m, path in modules.items():
        for n in _imports(path, modules):
            a, b = _folder(path), _folder(modules[n])
            if a != b:
                edges.setdefault((a, b), f"{m} → {n}")
    for (a, b), example in edges.items():
        assert (b, a) not in edges, f"packages {a} and {b} import each other: {example}; {edges[(b, a)]}"
    assert ("gain_design", "spacemanip") in edges  # the one arrow there is (a check that the graph is read)


# The layers, lowest first: a module may import its own layer's and the layers below, never one above, and two
# packages on one floor never import each other.  The top-level package's __init__ (the public API) is a floor of its
# own; the command line sits above it, and the gain design's subcommand above the command line.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("spacemanip.errors",),
    ("spacemanip.model",),
    ("spacemanip.config", "spacemanip.data"),
    ("spacemanip.outcome",),
    ("spacemanip.run",),
    ("spacemanip.view",),
    ("spacemanip",),
    ("spacemanip.campaign", "spacemanip.hil"),
    ("spacemanip.cli",),
    ("spacemanip.gain_design",),
)
# Imports up the layers, each inside a function and loaded only when it runs, each with its reason.
UPWARD = {
    ("spacemanip.outcome.results", "spacemanip.view.plots"): "Result.plot and Result.save draw the run when asked",
    ("spacemanip.outcome.results", "spacemanip.view.replay"): "Result.animate writes the replay when asked",
}


def _package(module: str) -> str:
    """The layer package that holds ``module``: the longest entry of :data:`LAYERS` it is, or lies under."""
    found = [p for floor in LAYERS for p in floor if module == p or module.startswith(p + ".")]
    assert found, f"{module} is in no layer of LAYERS (add it to the floor it belongs to)"
    return max(found, key=len)


def _floor(package: str) -> int:
    return next(i for i, floor in enumerate(LAYERS) if package in floor)


def test_the_tree_shows_the_layers():
    """Each folder of LAYERS exists, and nothing sits beside them at the package's top but the listed modules."""
    top = {p.name.removesuffix(".py") for p in (ROOT / "spacemanip").iterdir() if not p.name.startswith(("_", "."))}
    # the gain design lives at the repository's top (gain_design/, installed as spacemanip.gain_design)
    listed = {p.split(".")[1] for floor in LAYERS for p in floor if p.count(".") == 1} - {"gain_design"}
    unlisted = top - listed - {"generated", "campaigns", "compiled"}  # the build's and the wheel's copies
    assert not unlisted, f"spacemanip/ holds {sorted(unlisted)}, in no layer of LAYERS"
    assert not listed - top, f"LAYERS names {sorted(listed - top)}, which spacemanip/ does not hold"


def test_no_import_runs_up_the_layers():
    """Every import of the project, at a module's top or inside a function, goes to its own floor or one below."""
    modules = _modules()
    wrong, used = [], set()
    for m, path in modules.items():
        a = _package(m)
        for n in _imports(path, modules):
            b = _package(n)
            if a == b or _floor(b) < _floor(a):
                continue
            where = (m, n) if (m, n) in UPWARD else None
            if where:
                used.add(where)
                continue
            side = "up" if _floor(b) > _floor(a) else "across"
            wrong.append(f"{m} ({a}) imports {n} ({b}): {side} the layers")
    assert not wrong, "\n".join(wrong)
    assert used == UPWARD.keys(), f"listed in UPWARD but not imported (take them off): {sorted(UPWARD.keys() - used)}"


def test_no_layer_package_imports_in_a_circle():
    """The module graph folded onto the layer packages (and their subpackages, run.native, view.replay...):
    no cycle, whatever the floors (the UPWARD imports, loaded only when called, aside)."""
    modules = _modules()
    # A package is its own node, and so is each module at the top (errors, cli), which belongs to no layer folder.
    packages = {m if modules[m].name == "__init__.py" or m.count(".") == 1 else m.rpartition(".")[0] for m in modules}

    def owner(m: str) -> str:
        return max((p for p in packages if m == p or m.startswith(p + ".")), key=len)

    graph: dict[str, set[str]] = {}
    for m, path in modules.items():
        a = owner(m)
        lazy_up = {n for (u, n) in UPWARD if u == m}  # loaded when called, listed with their reasons
        graph.setdefault(a, set()).update(owner(n) for n in _imports(path, modules) - lazy_up if owner(n) != a)
    state: dict[str, int] = {}

    def visit(p: str, trail: list[str]) -> None:
        state[p] = 1
        for q in sorted(graph.get(p, ())):
            if state.get(q) == 1:
                pytest.fail(f"package cycle: {' → '.join([*trail[trail.index(q) :], q])}")
            if q not in state:
                visit(q, [*trail, q])
        state[p] = 2

    for p in sorted(graph):
        if p not in state:
            visit(p, [p])


def test_a_lower_layer_loads_without_the_layers_above_it():
    """Importing the model's layouts or the settings' schema loads neither CasADi nor a run, a plot or pandas: the
    package's ``__init__`` imports its public names when they are first used."""
    code = (
        "import sys, spacemanip.model.layout, spacemanip.config.schema, spacemanip.errors; "
        "print(sorted(m for m in ('casadi', 'matplotlib', 'pandas', 'spacemanip.run', 'spacemanip.view') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    assert out.stdout.strip() == "[]"
    code = "import spacemanip; print(spacemanip.Scenario.__module__, spacemanip.simulate.__module__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    assert out.stdout.split() == ["spacemanip.config.scenario", "spacemanip.run.simulation"]


def test_the_pyproject_installs_the_names_this_test_reads():
    """The wheel puts no generic top-level name into site-packages: gain_design/ is spacemanip.gain_design."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    assert pyproject["package-dir"]["spacemanip.gain_design"] == "gain_design"
    assert all(p.split(".")[0] == "spacemanip" for p in pyproject["packages"]), pyproject["packages"]
    entry = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["entry-points"]
    assert entry["spacemanip.commands"]["tune"] == "spacemanip.gain_design.command:register"


def _function_imports(tree: ast.Module, modules: dict[str, Path]):
    """The project imports inside functions of ``tree``: (line, module) of each."""
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in modules:
                    yield node.lineno, node.module
                elif isinstance(node, ast.Import):
                    yield from ((node.lineno, a.name) for a in node.names if a.name in modules)


def test_project_imports_inside_functions_say_why():
    """A project import belongs at the top of its module; one inside a function has a comment saying why (above
    it or the imports it opens with, or on its line): a lazy import for start-up time, an optional extra."""
    modules = _modules()
    silent = []
    for name, path in modules.items():
        lines = path.read_text(encoding="utf-8").splitlines()
        for lineno, module in _function_imports(ast.parse("\n".join(lines)), modules):
            i = lineno - 1
            while i > 0 and lines[i - 1].strip().startswith(("from ", "import ")):
                i -= 1  # up over the imports just above it
            if "#" not in lines[lineno - 1] and not lines[i - 1].strip().startswith("#"):
                silent.append(f"{name}:{lineno} imports {module} inside a function with no comment saying why")
    assert not silent, "\n".join(silent)


def test_the_run_time_never_imports_the_derivation():
    """Nothing under spacemanip/ or gain_design/ names derive or sympy; a run leaves neither in sys.modules."""
    for path in _modules().values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                assert not any(n.split(".")[0] in ("derive", "sympy") for n in names), path
    code = (
        "import sys, spacemanip; a = {m for m in sys.modules if m.split('.')[0] in ('derive', 'sympy')}; "
        "spacemanip.simulate(duration=0.6); b = {m for m in sys.modules if m.split('.')[0] in ('derive', 'sympy')}; "
        "print(sorted(a | b))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    assert out.stdout.strip() == "[]"


BUDGET = 420  # lines a module may have before it must say why, here
CEILING = 700  # lines no module may have, whatever its reason
# The modules over the budget, each with its reason: the test reads this list, not the modules' own prose.
LONGER = {
    "spacemanip.cli": "every subcommand's options, examples and exit codes in one parser, the top floor",
    "spacemanip.config.scenario": "a case's dataclasses, its three constructors, the two rules the schema cannot say",
    "spacemanip.config.schema": "the one schema of every setting: each key's checks, relations, bound, units",
    "spacemanip.model.backend": "the build, its cache and the two back ends that share one calling convention",
    "spacemanip.run.case": "every consumer's case in one home: its checks whatever built it, size, time, inputs",
    "spacemanip.run.simulation": "the compiled loop's entry points (a run, lanes, threads), both ends of its records",
    "spacemanip.outcome.metrics": "every metric of a run, and the check that a loaded record's are its series'",
    "spacemanip.outcome.results": "a run's record both ways (columns, save, checked load): nothing else reads them",
    "spacemanip.campaign.store": "a results folder's record: its identity, the chunks checked on load, merge, series",
    "spacemanip.campaign.design": "what a campaign file may say and every check of it, before its folder exists",
    "spacemanip.campaign.runner": "a campaign's runs on processes or Dask, by task and by series, and a run alone",
    "spacemanip.hil.udp": "the protocol and both of its ends, so the packet format and its checks have one home",
    "spacemanip.campaign.report": "every section of report.md in one place: rates, failures by physics, give, plots",
    "spacemanip.gain_design.synthesis": "the design, its checks and the report's text and JSON: printed, saved agree",
    "spacemanip.gain_design.requirement": "what a design may ask and every check of it, before its folder exists",
    "spacemanip.gain_design.search": "the search's state in one place (candidates, CMA-ES, resume): a kill resumes it",
}


def test_modules_stay_small_or_say_why():
    sizes = {name: path.read_text(encoding="utf-8").count("\n") for name, path in _modules().items()}
    over = {name for name, lines in sizes.items() if lines > BUDGET}
    unlisted = {name: sizes[name] for name in over - LONGER.keys()}
    assert not unlisted, f"over {BUDGET} lines with no reason in LONGER: {unlisted}"
    stale = sorted(LONGER.keys() - over)
    assert not stale, f"listed in LONGER but within the budget now (take them off): {stale}"
    assert all(sizes[name] <= CEILING for name in over), {n: sizes[n] for n in over if sizes[n] > CEILING}


# The hand-written C files over the same budget, each with its reason (generated/ is make derive's, not counted).
LONGER_C = {
    "spacemanip/run/native/rigid_modes.c": "the rim's contact modes and the complementarity that picks them, one stage",
}


def test_c_files_stay_small_or_say_why():
    files = [p for folder in (*PACKAGES, "examples", "tests") for p in sorted((ROOT / folder).rglob("*.[ch]"))]
    sizes = {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8").count("\n") for p in files}
    assert any(name.endswith("sm_sim.h") for name in sizes), "the drivers' C files were not found"
    over = {name for name, lines in sizes.items() if lines > BUDGET}
    unlisted = {name: sizes[name] for name in over - LONGER_C.keys()}
    assert not unlisted, f"over {BUDGET} lines with no reason in LONGER_C: {unlisted}"
    stale = sorted(LONGER_C.keys() - over)
    assert not stale, f"listed in LONGER_C but within the budget now (take them off): {stale}"
    assert all(sizes[name] <= CEILING for name in over), {n: sizes[n] for n in over if sizes[n] > CEILING}


def _public_api():
    import importlib

    for name in _modules():
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
                yield f"{name}.{attr}", obj


def test_every_public_function_and_class_has_a_docstring_naming_its_parameters():
    """As python-control's docstring test does: each parameter of a public callable appears in its docstring."""
    missing = []
    for qualname, obj in _public_api():
        doc = inspect.getdoc(obj) or ""
        if not doc:
            missing.append(f"{qualname}: no docstring")
            continue
        target = obj.__init__ if inspect.isclass(obj) and "__init__" in vars(obj) else obj
        if inspect.isclass(obj) and target is obj:
            continue  # a dataclass or protocol: its fields are documented as attributes
        try:
            params = [p for p in inspect.signature(target).parameters if p not in ("self", "cls", "args", "kwargs")]
        except (TypeError, ValueError):
            continue
        text = doc + (inspect.getdoc(target) or "")
        missing += [f"{qualname}: parameter {p!r} not in its docstring" for p in params if p not in text]
    assert not missing, "\n".join(missing)


def test_every_public_module_puts_its_all_right_after_the_imports():
    for name, path in _modules().items():
        body = ast.parse(path.read_text(encoding="utf-8")).body
        if name == "spacemanip.gain_design":
            continue  # gain_design/__init__ only describes the package
        head = [n for n in body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
        rest = [n for n in head if not isinstance(n, (ast.Import, ast.ImportFrom))]
        if not rest:
            continue  # nothing but imports (or an empty package marker)
        first = rest[0]
        assert head.index(first) == len(head) - len(rest), f"{name}: an import after other statements"
        assert isinstance(first, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in first.targets), (
            f"{name}: __all__ must come right after the imports"
        )


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_names(tree: ast.Module) -> set[str]:
    """A module's own private names: its top-level functions, classes and assignments, its classes' methods."""
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, ast.ClassDef):
            names.update(n.name for n in node.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)))
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(t.id for t in targets if isinstance(t, ast.Name))
    return {n for n in names if _is_private(n)}


def test_no_private_name_is_used_outside_its_module():
    """A leading underscore means "this module's own": no other module (benchmarks included) imports or calls it."""
    modules = _modules()
    trees = {name: ast.parse(path.read_text(encoding="utf-8")) for name, path in modules.items()}
    owners: dict[str, set[str]] = {}
    for name, tree in trees.items():
        for private in _private_names(tree):
            owners.setdefault(private, set()).add(name)
    users = {**trees, **{f"benchmarks.{p.stem}": ast.parse(p.read_text()) for p in (ROOT / "benchmarks").glob("*.py")}}
    crossing = []
    for name, tree in users.items():
        own = _private_names(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in modules and node.level == 0:
                crossing += [f"{name} imports {node.module}.{a.name}" for a in node.names if _is_private(a.name)]
            elif isinstance(node, ast.Attribute) and node.attr in owners and node.attr not in own:
                if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                    crossing.append(f"{name} uses {node.attr} of {sorted(owners[node.attr])}")
    assert not crossing, crossing
