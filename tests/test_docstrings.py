"""Every public object is documented, and every module shows itself in a runnable example
(as python-control's docstrings_test does): the examples run as doctests in ``make test``."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import workbench

MODULES = [info.name for info in pkgutil.walk_packages(workbench.__path__, "workbench.")
           if not info.name.endswith("__main__")]
#: Modules without examples of their own: the command line (its tests call every command)
#: and the version string.
NO_EXAMPLES = ("workbench._version", "workbench.cli")


def _public(module):
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            yield name, obj


@pytest.mark.parametrize("name", MODULES)
def test_public_objects_have_docstrings(name):
    module = importlib.import_module(name)
    assert (module.__doc__ or "").strip(), f"{name} has no module docstring"
    missing = []
    for obj_name, obj in _public(module):
        if not inspect.getdoc(obj):
            missing.append(obj_name)
        if inspect.isclass(obj):
            for meth, member in vars(obj).items():
                if inspect.isfunction(member) and not meth.startswith("_") and not inspect.getdoc(getattr(obj, meth)):
                    missing.append(f"{obj_name}.{meth}")
    assert missing == []


@pytest.mark.parametrize("name", [m for m in MODULES if not m.startswith(NO_EXAMPLES)])
def test_every_module_has_a_runnable_example(name):
    module = importlib.import_module(name)
    if not [n for n, _ in _public(module)]:
        pytest.skip(f"{name} defines nothing public")
    assert ">>> " in inspect.getsource(module), f"{name} has no Examples section"
