"""Registry of seam-detection methods: a name -> (function, parameter dataclass).

A method is a function ``run(rgb, params, keep_stages) -> Detection`` taking
a validated ``(H, W, 3)`` uint8 image and an instance of its own parameter
dataclass. Add one with :func:`register_method`; :func:`pipeline.detect`
finds it by name.
"""

from __future__ import annotations

import dataclasses
from importlib import import_module
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

__all__ = ["DEFAULT_METHOD", "MethodParams", "MethodInfo", "register_method", "get_method", "is_method",
           "available_methods", "make_params"]

# The one default of the library, the command line and the experiment files:
# the detector that holds on the most scenes (README "Results").
DEFAULT_METHOD = "robust"


class MethodParams:
    """Base of every method's parameter dataclass: checks with one-line errors, and ``to_dict``."""

    def _require(self, checks: list[tuple[bool, str]]) -> None:
        """Raise ``ValueError("<Params>: <message>")`` for the first failed ``(ok, message)``."""
        for ok, message in checks:
            if not ok:
                raise ValueError(f"{type(self).__name__}: {message}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class MethodInfo:
    name: str
    run: Callable
    params_type: type
    description: str = ""
    # The method takes ``plane=`` (a :class:`pipeline.plane.SeamPlane` or None) to judge candidates in mm.
    uses_plane: bool = False


_REGISTRY: dict[str, MethodInfo] = {}


def register_method(name: str, params_type: type, description: str = "", uses_plane: bool = False) -> Callable:
    """Decorator: register ``run(rgb, params, keep_stages) -> Detection`` under ``name``.

    Parameters
    ----------
    name : str
        Method name used by ``detect(..., method=name)`` and ``--method``.
    params_type : dataclass type
        Its parameters; ``detect`` builds it from a dict of overrides.
    description : str
        One line for ``available_methods`` listings.
    uses_plane : bool
        ``run`` also takes ``plane=`` (camera and seam plane, or None), given
        when the caller knows them.
    """
    if not dataclasses.is_dataclass(params_type):
        raise TypeError(f"params_type of method {name!r} must be a dataclass, got {params_type!r}")

    def decorator(run: Callable) -> Callable:
        _REGISTRY[name] = MethodInfo(name, run, params_type, description, uses_plane)
        return run

    return decorator


def available_methods() -> list[str]:
    """Names of the registered methods, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def get_method(name: str) -> MethodInfo:
    """The registered method ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    if name not in _REGISTRY and name in _BUILTIN:
        # Only the module that defines it: a robust detection does not pay for the others' libraries.
        import_module(f"{__name__}.{_BUILTIN[name]}")
    if name not in _REGISTRY:
        _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown detection method {name!r}; available: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def is_method(name: str) -> bool:
    """Whether ``name`` is a registered or built-in method, without loading its module (a name check is cheap:
    the paper's module loads numba, a second)."""
    return name in _REGISTRY or name in _BUILTIN


@lru_cache(maxsize=None)
def _adapter(params_type: type):
    """The pydantic validator of one parameter dataclass, built once (a sweep validates thousands)."""
    from pydantic import TypeAdapter

    return TypeAdapter(params_type)


def make_params(info: MethodInfo, params=None):
    """Build the method's parameter dataclass from None, an instance, or a dict of overrides.

    A dict is validated field by field against the dataclass's annotations
    (pydantic): an unknown key, a value of the wrong type (a boolean where a
    number is expected included) or one the dataclass's own checks refuse
    raises ``ValueError`` with one line naming the field.
    """
    if params is None:
        return info.params_type()
    if isinstance(params, info.params_type):
        return params
    if not isinstance(params, dict):
        raise TypeError(f"params for method {info.name!r} must be a dict or {info.params_type.__name__}, got {type(params).__name__}")
    fields = {f.name: f for f in dataclasses.fields(info.params_type)}
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ValueError(f"unknown parameter {unknown[0]!r} for method {info.name!r}; known: {', '.join(sorted(fields))}")
    for name, value in params.items():
        # pydantic reads True as 1: a switch given where a number belongs is a mistake.
        if isinstance(value, bool) and "bool" not in str(fields[name].type):
            raise ValueError(f"{name}: expected {fields[name].type}, got {str(value).lower()}")
    from pydantic import ValidationError

    try:
        return _adapter(info.params_type).validate_python(params)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        raise ValueError(f"{where}: {message}" if where else message) from None


# The built-in methods and the module that registers each.
_BUILTIN = {"robust": "robust", "paper": "paper", "paper_plus": "paper_plus", "otsu": "classic",
            "roi_threshold": "classic", "learned": "learned"}


def _load_builtin() -> None:
    # Importing registers them; done lazily so that importing the registry is cheap.
    from . import classic, learned, paper, paper_plus, robust  # noqa: F401
