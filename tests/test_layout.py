"""The package's import graph: no cycles, layers import only downward, no private names across
modules. Every import counts, the ones inside functions and under ``TYPE_CHECKING`` included: a
cycle hidden in a function is still a cycle, and one through the annotations still ties the
modules' meanings to each other (the type checker, and a reader, follow it). A core dependency
is imported at a module's top, an extra's where it is needed."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "ec2c_gym"

#: The layers, bottom to top (the layout map of docs/development.md). A module may import its
#: own layer and the ones below it. ``cluster`` (connecting to Ray) is a leaf every scale-out
#: layer uses. A layer names packages (``tasks``) or modules (``tasks.plug``); a module belongs
#: to the longest name that holds it. The task layer is split around the env machinery: a task
#: module (its ``Task`` and its env class) builds on the env base, which builds on the task base;
#: the registry and what reads it sit above every task.
TASK_MODULES = ("tasks.plug", "tasks.wipe", "tasks.toss", "tasks.conveyor", "tasks.microwave")
LAYERS = (
    ("_core", "robot", "cluster", "torch_device"),
    ("tasks",),
    ("envs",),
    TASK_MODULES,
    ("envs.registry", "envs.wrappers"),
    ("operators",),
    ("teleop",),
    ("chunking",),
    ("datasets",),
    ("policies",),
    ("rl",),
    ("studies",),
    ("cli", "__main__", ""),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def package_of(path: Path) -> str:
    """The package a module's relative imports start from."""
    this = module_name(path)
    return this if path.name == "__init__.py" else this.rpartition(".")[0]


def targets(
    node: ast.Import | ast.ImportFrom, package: str, known: set[str]
) -> list[tuple[str, str]]:
    """(imported module, imported name or "") of one import statement: ``from a import b`` is
    module ``a.b`` where that is a module, else name ``b`` of ``a``; relative imports resolved."""
    if isinstance(node, ast.Import):
        return [(alias.name, "") for alias in node.names]
    base = node.module or ""
    if node.level:
        prefix = package.split(".")[: len(package.split(".")) - node.level + 1]
        base = ".".join([*prefix, base] if base else prefix)
    found = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        found.append((sub, "") if sub in known else (base, alias.name))
    return found


def is_project(module: str) -> bool:
    return module.split(".")[0] == "ec2c_gym"


def imports(path: Path, known: set[str]) -> list[tuple[str, str, int]]:
    """(imported module, imported name or "", line) of every project import in ``path``."""
    found: list[tuple[str, str, int]] = []
    package = package_of(path)
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.extend(
                (module, name, node.lineno)
                for module, name in targets(node, package, known)
                if is_project(module)
            )
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods) | {"ec2c_gym._core"}
    return {m: {dst for dst, _, _ in imports(p, known) if dst != m} for m, p in mods.items()}


def layer(module: str) -> int:
    """The layer of ``module``: that of the longest layer name holding it."""
    parts = module.split(".")[1:]
    for n in range(len(parts), 0 if parts else -1, -1):
        name = ".".join(parts[:n])
        for i, names in enumerate(LAYERS):
            if name in names:
                return i
    raise AssertionError(f"{module} is in no layer of LAYERS")


def test_every_task_module_is_named():
    """A task module missing from :data:`TASK_MODULES` would fall into the task base's layer,
    below the env base it imports."""
    found = {
        f"tasks.{p.stem}"
        for p in (PACKAGE / "tasks").glob("*.py")
        if "from ec2c_gym.envs.base import" in p.read_text()
    }
    assert found == set(TASK_MODULES)


def test_no_import_cycles():
    g = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def connect(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(g.get(v, ())):
            if w not in g:
                continue
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            connect(v)
    assert not cycles, f"import cycles: {cycles}"


def test_layers_import_downward():
    bad = [
        f"{src} imports {dst}"
        for src, dsts in graph().items()
        for dst in dsts
        if layer(dst) > layer(src)
    ]
    assert not bad, "\n".join(sorted(bad))


def test_no_private_names_across_modules():
    mods = modules()
    known = set(mods) | {"ec2c_gym._core"}
    bad = [
        f"{module_name(path)}:{line} imports {name} from {src}"
        for path in mods.values()
        for src, name, line in imports(path, known)
        if name.startswith("_") and not name.startswith("__") and src != module_name(path)
    ]
    assert not bad, "\n".join(sorted(bad))


def test_the_graph_sees_imports():
    """The checks above would pass on an empty graph: this one knows real edges, one of them
    only under ``TYPE_CHECKING``."""
    g = graph()
    assert "ec2c_gym.robot.config" in g["ec2c_gym.robot.arm"]
    assert "ec2c_gym._core" in g["ec2c_gym.robot.arm"]
    assert "ec2c_gym.tasks.base" in g["ec2c_gym.tasks.view"]


#: The optional extras' packages: a module that imports one at its top is only imported where
#: it is needed, from inside a function, so that ``import ec2c_gym`` never pulls an extra.
EXTRA_PACKAGES = {"torch", "lerobot", "ray", "stable_baselines3", "diffusers", "datasets"}


def top_level_imports(path: Path, known: set[str]) -> tuple[set[str], set[str]]:
    """(project modules, third-party top packages) imported at module level (not in functions,
    not under ``TYPE_CHECKING``)."""
    project: set[str] = set()
    third: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for module, _ in targets(node, package_of(path), known):
                if is_project(module):
                    project.add(module)
                else:
                    third.add(module.split(".")[0])
    return project, third


def function_imports(mods: dict[str, Path], known: set[str]) -> list[tuple[str, int, str]]:
    """(module, line, imported module) of every import inside a function of ``mods``."""
    found = []
    for m, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for inner in ast.walk(node):
                if isinstance(inner, (ast.Import, ast.ImportFrom)):
                    for target, _ in targets(inner, package_of(path), known):
                        found.append((m, inner.lineno, target))
    return found


def test_imports_inside_functions_are_only_for_modules_that_pull_an_extra():
    mods = modules()
    known = set(mods) | {"ec2c_gym._core"}
    tops = {m: top_level_imports(p, known) for m, p in mods.items()}
    heavy = {m for m, (_, third) in tops.items() if third & EXTRA_PACKAGES}

    def parents(m: str) -> set[str]:  # importing a.b.c runs a and a.b first
        parts = m.split(".")
        return {".".join(parts[:i]) for i in range(1, len(parts))}

    grew = True
    while grew:  # what imports a heavy module at its top, or sits in a heavy package, is heavy
        more = {m for m, (project, _) in tops.items() if (project | parents(m)) & heavy} - heavy
        heavy |= more
        grew = bool(more)
    assert "ec2c_gym" not in heavy, "import ec2c_gym pulls an extra"
    light = [
        f"{m}:{line} imports {target} in a function"
        for m, line, target in function_imports(mods, known)
        if is_project(target) and target not in heavy and target != m
    ]
    assert not light, "\n".join(sorted(set(light)))


#: In-function imports of a core dependency that stay in their function: the viewer opens a
#: window, and importing it where there is no display fails.
NEEDS_A_DISPLAY = {"mujoco.viewer"}


def core_import_names() -> set[str]:
    """The top-level import names of the distributions in pyproject.toml's [project]
    dependencies (``matplotlib`` gives ``matplotlib``, ``mpl_toolkits`` and ``pylab``)."""

    def canonical(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = {canonical(re.split(r"[\s<>=!~;\[]", d, maxsplit=1)[0]) for d in project["dependencies"]}
    return {
        name
        for name, dists in importlib.metadata.packages_distributions().items()
        if any(canonical(d) in core for d in dists)
    }


def test_core_dependencies_are_imported_at_the_top():
    """An extra's package (torch, lerobot, ray, ...) may be imported inside a function, so that
    the module imports without the extra; a core dependency is always there, so a function
    that imports one only hides what the module needs."""
    core = core_import_names()
    assert {"numpy", "gymnasium", "mujoco", "matplotlib", "imageio", "tqdm"} <= core
    mods = modules()
    known = set(mods) | {"ec2c_gym._core"}
    inside = [
        f"{m}:{line} imports {target} in a function"
        for m, line, target in function_imports(mods, known)
        if target.split(".")[0] in core and target not in NEEDS_A_DISPLAY
    ]
    assert not inside, "\n".join(sorted(set(inside)))
