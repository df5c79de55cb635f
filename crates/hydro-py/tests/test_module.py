"""The package surface (hydro-py's lib.rs and python/hydro/__init__.py):
exports, constants, docstrings on every public object, type stubs."""

from __future__ import annotations

import inspect
from pathlib import Path

import hydro
import hydro._hydro as ext


def test_exports() -> None:
    assert sorted(hydro.__all__) == sorted(ext.__all__)
    for name in hydro.__all__:
        assert getattr(hydro, name) is getattr(ext, name)
    assert hydro.CONTROLLERS == ("ppf-rise-nn", "rise-nn", "rise")
    # Every law simulate runs by name (hydro-sim's laws::LAWS): the paper's
    # three first, then computed torque on the torque arm.
    assert hydro.LAWS == hydro.CONTROLLERS + ("computed-torque",)
    assert hydro.__version__.count(".") == 2


def public_members(obj: object):
    for name, member in inspect.getmembers(obj):
        if not name.startswith("_"):
            yield name, member


def test_every_public_object_has_a_docstring() -> None:
    missing = []
    for name in hydro.__all__:
        obj = getattr(hydro, name)
        if not (inspect.isclass(obj) or callable(obj)):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for member_name, member in public_members(obj):
                if not (getattr(member, "__doc__", None) or "").strip():
                    missing.append(f"{name}.{member_name}")
    for module in ("hydro.plot", "hydro._frames"):
        mod = __import__(module, fromlist=["_"])
        for name, member in public_members(mod):
            if callable(member) and getattr(member, "__module__", None) == module:
                if not (member.__doc__ or "").strip():
                    missing.append(f"{module}.{name}")
    assert not missing, missing


def test_docstrings_are_google_style() -> None:
    assert "Args:" in hydro.simulate.__doc__ and "Returns:" in hydro.simulate.__doc__
    assert "Raises:" in hydro.Controller.update.__doc__
    assert str(inspect.signature(hydro.simulate)) == "(scenario, controller=None, adaptive_rtol=None)"  # None: ppf-rise-nn
    assert "controller='ppf-rise-nn'" in str(inspect.signature(hydro.Controller))


def test_the_package_is_typed() -> None:
    root = Path(hydro.__file__).parent
    assert (root / "py.typed").is_file() and (root / "_hydro.pyi").is_file()
