"""The type stub gyrowheel.pyi describes what the module has: the same functions,
classes, methods and properties, and the same parameter names."""

import ast
import inspect
from pathlib import Path

import gyrowheel as gw

STUB = Path(__file__).resolve().parents[1] / "gyrowheel.pyi"
ALIASES = {"ArrayLike", "PathLike", "FloatArray", "Table", "Progress"}


def stub_tree():
    return ast.parse(STUB.read_text())


def public(names):
    return {n for n in names if not n.startswith("_")}


def test_installed_stub_is_this_stub():
    installed = Path(gw.__file__).with_name("__init__.pyi")
    assert installed.read_text() == STUB.read_text()
    assert Path(gw.__file__).with_name("py.typed").exists()


def test_stub_names_are_the_module_names():
    tree = stub_tree()
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets)
    module = public(n for n in dir(gw) if not inspect.ismodule(getattr(gw, n)))
    assert public(names) - ALIASES == module


def test_stub_methods_and_parameters_match():
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            check_params(getattr(gw, node.name), node)
        if isinstance(node, ast.ClassDef) and node.name != "GyroWheelError":
            cls = getattr(gw, node.name)
            members = {m.name: m for m in node.body if isinstance(m, ast.FunctionDef)}
            assert public(members) == public(dir(cls)), node.name
            for name, m in members.items():
                if name.startswith("_") and name != "__init__":
                    continue
                attr = cls if name == "__init__" else getattr(cls, name)
                if not isinstance(attr, property) and not is_getter(attr):
                    check_params(attr, m)


def is_getter(attr):
    return type(attr).__name__ == "getset_descriptor"


def check_params(obj, node):
    sig = inspect.signature(obj)
    runtime = [p for p in sig.parameters if p not in ("self", "cls")]
    declared = [a.arg for a in node.args.args if a.arg != "self"]
    assert runtime == declared, f"{node.name}: {runtime} vs {declared}"
    defaults = node.args.defaults
    stub_defaults = dict(zip(declared[len(declared) - len(defaults):], (ast.literal_eval(d) for d in defaults)))
    for name, p in sig.parameters.items():
        if p.default is not inspect.Parameter.empty:
            assert stub_defaults.get(name, "<none>") == p.default, f"{node.name}: default of {name}"
