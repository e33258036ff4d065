"""The ``_core.pyi`` stubs match the compiled module: every class, method, property and function
in one is in the other (public names; what the stubs document is what Python can call)."""

from __future__ import annotations

import ast
from pathlib import Path

from ec2c_gym import _core

STUB = Path(_core.__file__).with_name("_core.pyi")
if not STUB.exists():  # an editable install keeps the stub beside the package sources
    STUB = Path(__file__).parents[1] / "ec2c_gym" / "_core.pyi"


def _stub_names() -> tuple[dict[str, set[str]], set[str]]:
    tree = ast.parse(STUB.read_text())
    classes: dict[str, set[str]] = {}
    functions: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            if any(isinstance(b, ast.Name) and b.id == "TypedDict" for b in node.bases):
                continue  # a typing aid (the dicts the stack returns), not a runtime class
            methods = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
            # Class attributes are stubbed as annotations (``FIELDS: ClassVar[...]``).
            attributes = {
                n.target.id
                for n in node.body
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
            }
            classes[node.name] = {m for m in methods | attributes if not m.startswith("_")}
        elif isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            functions.add(node.name)
    return classes, functions


def test_every_stubbed_name_exists_in_the_module():
    classes, functions = _stub_names()
    for name in functions:
        assert callable(getattr(_core, name, None)), name
    for cls, members in classes.items():
        obj = getattr(_core, cls, None)
        assert obj is not None, cls
        for member in members:
            assert hasattr(obj, member), f"{cls}.{member}"


def test_every_public_name_of_the_module_is_stubbed():
    classes, functions = _stub_names()
    for name in dir(_core):
        if name.startswith("_"):
            continue
        obj = getattr(_core, name)
        if isinstance(obj, type):
            assert name in classes, name
            if issubclass(obj, Exception):
                continue
            public = {m for m in vars(obj) if not m.startswith("_")}
            missing = public - classes[name]
            assert not missing, f"{name}: {sorted(missing)} not in the stub"
        elif callable(obj):
            assert name in functions, name
