"""Checks shared by the configuration dataclasses, and flat settings turned into configs.

Every check raises :class:`~workbench.errors.ConfigError` naming the class, the field and
the value, so that a user sees at once what to change.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Tank:
...     volume_m3: float = 1.0
...     def __post_init__(self) -> None:
...         require_positive(self, "volume_m3")
>>> Tank(-2.0)
Traceback (most recent call last):
...
workbench.errors.ConfigError: Tank.volume_m3 must be finite and > 0, got -2.0
>>> config_from_settings(Tank, {"volume_m3": 3.0})
Tank(volume_m3=3.0)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, TypeVar

from workbench.errors import ConfigError

__all__ = ["require_positive", "require_finite", "require_int", "require_range", "check_keys",
           "config_from_settings", "split_settings"]

T = TypeVar("T")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def require_positive(config: Any, *names: str, allow_zero: bool = False) -> None:
    """Raise ConfigError unless each named field of ``config`` is a finite number > 0 (≥ 0)."""
    for name in names:
        value = getattr(config, name)
        ok = _is_number(value) and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
        if not ok:
            bound = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{type(config).__name__}.{name} must be finite and {bound}, got {value!r}")


def require_finite(config: Any, *names: str) -> None:
    """Raise ConfigError unless each named field of ``config`` is a finite number."""
    for name in names:
        value = getattr(config, name)
        if not (_is_number(value) and math.isfinite(value)):
            raise ConfigError(f"{type(config).__name__}.{name} must be a finite number, got {value!r}")


def require_int(config: Any, *names: str, minimum: int = 1) -> None:
    """Raise ConfigError unless each named field of ``config`` is an integer >= ``minimum``."""
    for name in names:
        value = getattr(config, name)
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
            raise ConfigError(f"{type(config).__name__}.{name} must be an integer >= {minimum}, got {value!r}")


def require_range(config: Any, name: str, low: float, high: float, *, low_open: bool = False,
                  high_open: bool = False) -> None:
    """Raise ConfigError unless field ``name`` of ``config`` lies in the interval from low to high."""
    value = getattr(config, name)
    ok = _is_number(value) and not math.isnan(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise ConfigError(f"{type(config).__name__}.{name} must be in {interval}, got {value!r}")


def split_settings(settings: Mapping[str, Any], prefix: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``({field: value} of the keys "prefix.field", the other keys)``."""
    inner = {k[len(prefix) + 1:]: v for k, v in settings.items() if k.startswith(prefix + ".")}
    rest = {k: v for k, v in settings.items() if not k.startswith(prefix + ".")}
    return inner, rest


def check_keys(cls: type, keys: Any, where: str | None = None, exclude: tuple[str, ...] = ()) -> None:
    """Raise ConfigError naming ``where`` (default the class) and the known keys if any of
    ``keys`` is not a field of the dataclass ``cls`` (less ``exclude``).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class Pipe:
    ...     length_m: float = 1.0
    >>> check_keys(Pipe, ["length_m", "width_m"], where="[pipe]")
    Traceback (most recent call last):
    ...
    workbench.errors.ConfigError: [pipe]: unknown setting(s) ['width_m']; known: ['length_m']
    """
    known = {f.name for f in dataclasses.fields(cls) if f.name not in exclude}
    unknown = sorted(set(keys) - known)
    if unknown:
        raise ConfigError(f"{where or cls.__name__}: unknown setting(s) {unknown}; known: {sorted(known)}")


def config_from_settings(cls: type[T], settings: Mapping[str, Any], where: str | None = None,
                         base: T | None = None, exclude: tuple[str, ...] = ()) -> T:
    """A frozen dataclass ``cls`` (or ``base`` replaced) with flat ``settings`` applied.

    Keys are field names; a field that is itself a dataclass takes ``"field.subfield"``
    keys. Unknown keys are a :class:`~workbench.errors.ConfigError` naming ``where`` (default
    the class name) and the known keys; the class's own validation checks the values.
    """
    where = where or cls.__name__
    known = {f.name: f for f in dataclasses.fields(cls) if f.name not in exclude}  # type: ignore[arg-type]
    current = base if base is not None else cls()
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in settings.items():
        head, _, tail = key.partition(".")
        if head not in known:
            raise ConfigError(f"{where}: unknown setting {key!r}; known: {sorted(known)}")
        field_value = getattr(current, head)
        if tail:
            if not dataclasses.is_dataclass(field_value):
                raise ConfigError(f"{where}: {head!r} has no fields; {key!r} is not a setting")
            nested.setdefault(head, {})[tail] = value
        elif dataclasses.is_dataclass(field_value) and not dataclasses.is_dataclass(value):
            sub = sorted(f.name for f in dataclasses.fields(field_value))
            raise ConfigError(f"{where}: {key!r} needs a field: {head}.{sub}")
        else:
            direct[head] = value
    for head, sub in nested.items():
        inner = getattr(current, head)
        direct[head] = config_from_settings(type(inner), sub, f"{where}.{head}", base=inner)
    try:
        return dataclasses.replace(current, **direct)  # type: ignore[type-var]
    except TypeError as exc:  # a value of the wrong type reached a comparison
        raise ConfigError(f"{where}: {exc}") from exc
