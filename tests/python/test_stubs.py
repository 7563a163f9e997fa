"""The shipped type stubs (_core.pyi, py.typed) describe the compiled module as built."""

from __future__ import annotations

import ast
import importlib.resources
import inspect

import manreg_core
from manreg_core import _core


def stub_tree() -> ast.Module:
    text = importlib.resources.files("manreg_core").joinpath("_core.pyi").read_text()
    return ast.parse(text)


def public(names):
    return {n for n in names if not n.startswith("_")}


def test_py_typed_ships():
    assert importlib.resources.files("manreg_core").joinpath("py.typed").is_file()


def test_stub_declares_every_public_name_and_member():
    tree = stub_tree()
    declared = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members = set()
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    members.add(item.target.id)
                elif isinstance(item, ast.Assign):
                    members.update(t.id for t in item.targets if isinstance(t, ast.Name))
            declared[node.name] = members
        elif isinstance(node, ast.FunctionDef):
            declared[node.name] = set()
    module_names = public(dir(_core))
    assert module_names <= set(declared), (
        f"missing from _core.pyi (run tools/gen-stubs): {sorted(module_names - set(declared))}")
    for name in module_names:
        obj = getattr(_core, name)
        if inspect.isclass(obj):
            own = public(vars(obj))
            missing = own - declared[name]
            assert not missing, f"{name}: members missing from _core.pyi: {sorted(missing)}"


def test_package_reexports_the_core():
    for name in public(dir(_core)):
        assert getattr(manreg_core, name) is getattr(_core, name)
