"""Typed, validated configuration.

Configuration is layered (package defaults, then the vehicle file, then the scenario, then
``--set key=value`` on the command line) and validated into dataclasses when it is loaded:
an unknown key, a wrong type or an out-of-range value raises :class:`ConfigError` naming the
file (or command-line argument) that supplied it, the dotted key and the reason.

Schemas are plain dataclasses.  Field metadata may carry ``min``, ``max`` (inclusive bounds),
``unit`` (documentation) and ``help``::

    @dataclass
    class CruiseParams:
        max_accel_mps2: float = field(default=2.0, metadata={"min": 0.0, "unit": "m/s^2"})
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from carma.core.errors import ConfigError

#: libyaml's safe loader where PyYAML has it (about 10x faster), else the pure-Python one.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

__all__ = [
    "ConfigLayers",
    "load_yaml",
    "parse_set_arguments",
    "validate_params",
    "to_plain",
]


def load_yaml(path: str | Path, *, what: str = "file") -> dict[str, Any]:
    """Read a YAML mapping; errors name the file (and line for syntax errors)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read {what}: {exc.strerror}") from exc
    try:
        data = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{path}:{where} invalid YAML: {problem}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def parse_set_arguments(items: Iterable[str]) -> list[tuple[str, dict[str, Any]]]:
    """``["a.b=1", "c=[1,2]"]`` -> layers, one per argument, values parsed as YAML."""
    layers = []
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected key=value")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        nested: dict[str, Any] = {}
        cursor = nested
        parts = key.split(".")
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        cursor[parts[-1]] = value
        layers.append((f"--set {item}", nested))
    return layers


class ConfigLayers:
    """Ordered configuration layers merged key by key; remembers which layer set each key."""

    def __init__(self) -> None:
        self.merged: dict[str, Any] = {}
        self.origins: dict[str, str] = {}

    def add(self, source: str, data: Mapping[str, Any] | None, *, prefix: str = "") -> "ConfigLayers":
        if data:
            if not isinstance(data, Mapping):
                raise ConfigError(f"{source}: expected a mapping, got {type(data).__name__}")
            target = self.merged
            if prefix:
                for part in prefix.split("."):
                    target = target.setdefault(part, {})
            self._merge(target, data, source, prefix)
        return self

    def add_file(self, path: str | Path, *, prefix: str = "", what: str = "config file") -> "ConfigLayers":
        return self.add(str(path), load_yaml(path, what=what), prefix=prefix)

    def _merge(self, target: dict[str, Any], data: Mapping[str, Any], source: str, path: str) -> None:
        for key, value in data.items():
            key = str(key)
            full = f"{path}.{key}" if path else key
            if isinstance(value, Mapping) and isinstance(target.get(key), dict):
                self._merge(target[key], value, source, full)
            else:
                target[key] = _copy_plain(value)
                self._mark(full, value, source)

    def _mark(self, full: str, value: Any, source: str) -> None:
        self.origins[full] = source
        if isinstance(value, Mapping):
            for key, sub in value.items():
                self._mark(f"{full}.{key}", sub, source)

    def section(self, key: str) -> Any:
        return self.merged.get(key, {})

    def build(self, schema: type, *, section: str = "", default_source: str = "configuration") -> Any:
        data = self.merged
        if section:
            for part in section.split("."):
                data = data.get(part, {}) if isinstance(data, dict) else {}
        return validate_params(schema, data, default_source, origins=self.origins, prefix=section)


def _copy_plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _copy_plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_plain(v) for v in value]
    return value


# ------------------------------------------------------------------ validation

class _Validator:
    def __init__(self, source: str, origins: Mapping[str, str] | None, prefix: str) -> None:
        self.source = source
        self.origins = origins or {}
        self.prefix = prefix

    def where(self, path: str) -> str:
        full = f"{self.prefix}.{path}" if self.prefix and path else (self.prefix or path)
        probe = full
        while probe:
            if probe in self.origins:
                return f"{self.origins[probe]}: key '{full}'"
            probe = probe.rpartition(".")[0]
        return f"{self.source}: key '{full}'"

    def fail(self, path: str, reason: str) -> typing.NoReturn:
        raise ConfigError(f"{self.where(path)}: {reason}")

    def dataclass_(self, cls: type, data: Any, path: str) -> Any:
        if isinstance(data, cls):
            return data
        if not isinstance(data, Mapping):
            self.fail(path, f"expected a mapping for {cls.__name__}, got {_describe(data)}")
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        unknown = [k for k in data if k not in fields]
        if unknown:
            known = ", ".join(sorted(fields)) or "none"
            key = f"{path}.{unknown[0]}" if path else str(unknown[0])
            self.fail(key, f"unknown key (known keys: {known})")
        kwargs = {}
        for name, field in fields.items():
            sub = f"{path}.{name}" if path else name
            if name in data:
                value = self.value(hints[name], data[name], sub)
                self.bounds(field, value, sub)
                kwargs[name] = value
            elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                self.fail(sub, "required key is missing")
        try:
            return cls(**kwargs)
        except (ValueError, TypeError) as exc:  # __post_init__ cross-field checks
            self.fail(path, str(exc))

    def bounds(self, field: dataclasses.Field, value: Any, path: str) -> None:
        meta = field.metadata
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if "min" in meta and value < meta["min"]:
                self.fail(path, f"{value} is below the minimum {meta['min']}{_unit(meta)}")
            if "max" in meta and value > meta["max"]:
                self.fail(path, f"{value} is above the maximum {meta['max']}{_unit(meta)}")
        if "choices" in meta and value not in meta["choices"]:
            self.fail(path, f"{value!r} is not one of {', '.join(map(repr, meta['choices']))}")

    def value(self, hint: Any, value: Any, path: str) -> Any:
        origin = typing.get_origin(hint)
        args = typing.get_args(hint)
        if hint is Any:
            return value
        if origin in (typing.Union, types.UnionType):
            if value is None and type(None) in args:
                return None
            errors = []
            for arg in args:
                if arg is type(None):
                    continue
                try:
                    return self.value(arg, value, path)
                except ConfigError as exc:
                    errors.append(exc)
            if len(errors) == 1:  # Optional[X]: say what X wanted, and that null is fine too
                reason = str(errors[0]).split(": ", 1)[-1]
                null = " or null" if type(None) in args else ""
                if reason.startswith("expected ") and ", got " in reason:
                    wanted, got = reason[len("expected "):].split(", got ", 1)
                    self.fail(path, f"expected {wanted}{null}, got {got}")
            self.fail(path, f"expected {_type_name(hint)}, got {_describe(value)}")
        if origin is typing.Literal:
            if value not in args:
                self.fail(path, f"{value!r} is not one of {', '.join(map(repr, args))}")
            return value
        if dataclasses.is_dataclass(hint):
            return self.dataclass_(hint, value, path)
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            if isinstance(value, hint):
                return value
            for member in hint:
                if value == member.value or (isinstance(value, str) and value.upper() == member.name):
                    return member
            self.fail(path, f"{value!r} is not one of {', '.join(m.name for m in hint)}")
        if origin in (list, tuple, set, frozenset) or hint in (list, tuple):
            if not isinstance(value, (list, tuple)):
                self.fail(path, f"expected a list, got {_describe(value)}")
            if origin is tuple and args and args[-1] is not Ellipsis:
                if len(args) != len(value):
                    self.fail(path, f"expected {len(args)} items, got {len(value)}")
                return tuple(self.value(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
            item = args[0] if args else Any
            items = [self.value(item, v, f"{path}[{i}]") for i, v in enumerate(value)]
            return (origin or list)(items) if origin in (tuple, set, frozenset) else items
        if origin in (dict, Mapping) or hint is dict:
            if not isinstance(value, Mapping):
                self.fail(path, f"expected a mapping, got {_describe(value)}")
            key_t, val_t = args if args else (Any, Any)
            return {self.value(key_t, k, f"{path}.{k}"): self.value(val_t, v, f"{path}.{k}")
                    for k, v in value.items()}
        if hint is bool:
            if not isinstance(value, bool):
                self.fail(path, f"expected true or false, got {_describe(value)}")
            return value
        if hint is int:
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(path, f"expected an integer, got {_describe(value)}")
            return value
        if hint is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.fail(path, f"expected a number, got {_describe(value)}")
            return float(value)
        if hint is str:
            if not isinstance(value, str):
                self.fail(path, f"expected a string, got {_describe(value)}")
            return value
        if hint is Path:
            if not isinstance(value, (str, Path)):
                self.fail(path, f"expected a path, got {_describe(value)}")
            return Path(value)
        return value


def _unit(meta: Mapping[str, Any]) -> str:
    return f" {meta['unit']}" if "unit" in meta else ""


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return f"the string {value!r}"
    if value is None:
        return "null"
    if isinstance(value, (dict, Mapping)):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return f"{type(value).__name__} {value!r}"


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def validate_params(schema: type, data: Mapping[str, Any] | Any, source: str, *,
                    origins: Mapping[str, str] | None = None, prefix: str = "") -> Any:
    """Validate ``data`` into an instance of the dataclass ``schema``."""
    return _Validator(source, origins, prefix).dataclass_(schema, data if data is not None else {}, "")


def to_plain(obj: Any) -> Any:
    """A dataclass (or nested values) as plain YAML/JSON-able data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.name
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj
