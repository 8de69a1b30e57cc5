"""Scene parameters: declaration, layering and validation.

A scene declares its parameters as a frozen dataclass whose fields are made by
:func:`param`, carrying the unit, the meaning, the admissible values and the
methods the parameter applies to.  :func:`resolve` layers the values as the
CLI gives them — defaults, then a TOML config file, then ``--set key=value`` —
and turns every bad value into an :class:`InputError` with one clear line,
before any work starts.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping


class InputError(ValueError):
    """Bad user input: reported as one line on stderr with exit code 2."""


def param(
    default: Any,
    *,
    unit: str = "",
    doc: str,
    positive: bool = False,
    finite: bool = True,
    choices: Iterable[str] | None = None,
    methods: Iterable[str] | None = None,
) -> Any:
    """Declare a scene parameter.

    Parameters
    ----------
    default
        The paper's value where it gives one.
    unit : str
        Physical unit shown by ``pvcell scenes`` ("" for dimensionless or
        arbitrary units).
    doc : str
        One-line meaning.
    positive : bool
        Reject zero and negative values.
    finite : bool
        Reject ``inf`` (numbers only); ``finite=False`` where ``inf`` means
        something, as ``relaxation_time = inf`` for no relaxation.
    choices : iterable of str, optional
        The admissible values of a string parameter.
    methods : iterable of str, optional
        The methods that use this parameter; setting it for another is an error.
    """
    metadata = {
        "unit": unit,
        "doc": doc,
        "positive": positive,
        "finite": finite,
        "choices": tuple(choices) if choices is not None else None,
        "methods": tuple(methods) if methods is not None else None,
    }
    return dataclasses.field(default=default, metadata=metadata)


def fields(cls: type) -> dict[str, dataclasses.Field]:
    """The parameter fields of a parameter class, by name."""
    return {f.name: f for f in dataclasses.fields(cls)}


def _types(cls: type) -> dict[str, type]:
    return typing.get_type_hints(cls)


def nearest(name: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _convert(name: str, value: Any, kind: type) -> Any:
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise InputError(f"parameter '{name}' expects true or false, got {value!r}")
    if kind is int:
        if isinstance(value, bool):
            raise InputError(f"parameter '{name}' expects an integer, got {value!r}")
        try:
            number = float(value) if isinstance(value, str) else value
            if isinstance(number, float) and not number.is_integer():
                raise ValueError
            return int(number)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"parameter '{name}' expects an integer, got {value!r}") from None
    if kind is float:
        if isinstance(value, bool):
            raise InputError(f"parameter '{name}' expects a number, got {value!r}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(f"parameter '{name}' expects a number, got {value!r}") from None
        if math.isnan(number):
            raise InputError(f"parameter '{name}' must not be NaN")
        return number
    if kind is str:
        if not isinstance(value, str):
            raise InputError(f"parameter '{name}' expects a string, got {value!r}")
        return value
    raise TypeError(f"unsupported parameter type {kind} for '{name}'")


def parse_assignments(assignments: Iterable[str]) -> dict[str, str]:
    """Split ``key=value`` strings from ``--set``."""
    values: dict[str, str] = {}
    for item in assignments:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects key=value, got {item!r}")
        values[key.strip()] = value.strip()
    return values


def read_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML file of parameter values (a flat table ``key = value``)."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as error:
        raise InputError(f"cannot read config file '{path}': {error.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"config file '{path}' is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"config file '{path}' is not valid TOML: {error}") from None
    nested = [key for key, value in data.items() if isinstance(value, dict)]
    if nested:
        raise InputError(f"config file '{path}' must be a flat table of parameters; found section '{nested[0]}'")
    return data


def resolve(cls: type, method: str, *layers: Mapping[str, Any], scene: str = "",
            check: Callable[[Any], None] | None = None) -> Any:
    """Build a parameter instance from defaults overridden by ``layers`` in order.

    ``check(instance)``, if given, runs after the per-parameter checks and
    before the class's own ``validate`` (the cost guard, :mod:`comparisons.guard`:
    a validation may build a little of the problem, which must not be huge).

    Raises
    ------
    InputError
        For an unknown name (with the nearest known one), a value of the wrong
        type, a non-positive value where a positive one is required, a string
        outside its choices, a parameter set for a method that does not use it,
        or whatever the class's own ``validate`` rejects.
    """
    known = fields(cls)
    types = _types(cls)
    values: dict[str, Any] = {}
    for layer in layers:
        for name, raw in layer.items():
            if name not in known:
                where = f"scene '{scene}'" if scene else cls.__name__
                raise InputError(f"unknown parameter '{name}' for {where}{nearest(name, known)}")
            meta = known[name].metadata
            if meta["methods"] is not None and method not in meta["methods"]:
                raise InputError(
                    f"parameter '{name}' applies only to method {', '.join(meta['methods'])}, not '{method}'"
                )
            values[name] = _convert(name, raw, types[name])
    for name, value in values.items():
        meta = known[name].metadata
        if isinstance(value, float) and meta["finite"] and math.isinf(value):
            raise InputError(f"parameter '{name}' must be finite, got {value}")
        if meta["positive"] and not value > 0:
            raise InputError(f"parameter '{name}' must be positive, got {value}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise InputError(
                f"parameter '{name}' must be one of {', '.join(meta['choices'])}; got '{value}'"
                f"{nearest(value, meta['choices'])}"
            )
    instance = cls(**values)
    if check is not None:
        check(instance)
    validate = getattr(instance, "validate", None)
    if validate is not None:
        validate(method)
    return instance


def require_below(params: Any, method: str, names: Iterable[str], limit: str, *, strict: bool = False) -> None:
    """Raise :class:`InputError` if any parameter in ``names`` exceeds the parameter ``limit``.

    Parameters that do not apply to ``method`` are not checked (they cannot
    be set for it, so they must not stop it).  ``strict`` also rejects
    equality (a mesh size equal to the domain size).
    """
    bound = getattr(params, limit)
    specs = fields(type(params))
    for name in names:
        methods = specs[name].metadata["methods"]
        if methods is not None and method not in methods:
            continue
        value = getattr(params, name)
        if value > bound or (strict and value == bound):
            relation = "must be smaller than" if strict else "is larger than"
            raise InputError(f"{name} = {value} {relation} {limit} = {bound}")


def as_dict(params: Any) -> dict[str, Any]:
    """Every resolved parameter, defaults included."""
    return dataclasses.asdict(params)
