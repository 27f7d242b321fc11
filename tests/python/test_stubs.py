"""The hand-written stubs of spherocyl._core match the compiled module, name for name and
parameter for parameter (so they cannot drift)."""

import ast
import inspect
import pathlib

import spherocyl
import spherocyl._core as core

STUB = pathlib.Path(spherocyl.__file__).with_name("_core.pyi")


def _params(fn: ast.FunctionDef) -> list[str]:
    names = [a.arg for a in fn.args.args]
    return [n for n in names if n != "self"]


def _runtime_params(obj) -> list[str]:
    return [p for p in inspect.signature(obj).parameters if p != "self"]


def test_stubs_match_the_module():
    tree = ast.parse(STUB.read_text())
    stub_funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    stub_classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    public = {n for n in dir(core) if not n.startswith("_")}
    assert public == set(stub_funcs) | set(stub_classes)
    for name, fn in stub_funcs.items():
        assert _params(fn) == _runtime_params(getattr(core, name)), name
    for cname, cls in stub_classes.items():
        runtime = getattr(core, cname)
        members = {n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)}
        runtime_public = {n for n in dir(runtime) if not n.startswith("_")}
        assert runtime_public == set(members) - {"__init__"}, cname
        for mname, fn in members.items():
            if mname == "__init__":
                assert _params(fn) == _runtime_params(runtime), cname
            elif not any(
                (isinstance(d, ast.Name) and d.id == "property")
                or (isinstance(d, ast.Attribute) and d.attr == "setter")
                for d in fn.decorator_list
            ):
                assert _params(fn) == _runtime_params(getattr(runtime, mname)), f"{cname}.{mname}"
            else:
                assert isinstance(inspect.getattr_static(runtime, mname), type(core.System.n)), f"{cname}.{mname}"
