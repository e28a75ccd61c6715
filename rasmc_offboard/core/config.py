"""Typed YAML configuration: dataclasses in, every problem out, never a traceback.

A config is a tree of frozen dataclasses. ``load`` walks the YAML mapping against the
dataclass type hints and collects *all* problems (unknown key, missing key, wrong type,
value out of range) as ``dotted.key: what is wrong``, so that a typo in a gain is an error
instead of a silent default. Ranges live next to the field as metadata (``bounds``).
A dataclass may add cross-field checks with a ``check(self) -> list[tuple[str, str]]``
method returning ``(key, message)`` pairs.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

import yaml

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class ConfigProblem:
    key: str
    message: str


class InputError(ValueError):
    """Bad input that is not one config key: an impossible combination, an unknown name."""


class ConfigError(Exception):
    """Raised with every problem found in one config source."""

    def __init__(self, source: str, problems: list[ConfigProblem]) -> None:
        self.source = source
        self.problems = problems
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        return [f"{self.source}: {p.key or '<top>'}: {p.message}" for p in self.problems]


def bounds(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
           le: float | None = None, doc: str = "") -> dict[str, Any]:
    """Field metadata: the allowed range of a number (applied elementwise to tuples)."""
    return {"gt": gt, "ge": ge, "lt": lt, "le": le, "doc": doc}


def _type_name(tp: Any) -> str:
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (tuple, list):
        return "a list"
    if origin is dict:
        return "a mapping"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(tp, str(tp))


class _Loader:
    def __init__(self) -> None:
        self.problems: list[ConfigProblem] = []

    def fail(self, key: str, message: str) -> None:
        self.problems.append(ConfigProblem(key, message))

    def value(self, tp: Any, raw: Any, key: str, meta: dict[str, Any]) -> Any:
        origin = get_origin(tp)
        if origin in (types.UnionType, typing.Union):
            options = [a for a in get_args(tp) if a is not type(None)]
            if raw is None:
                return None
            return self.value(options[0], raw, key, meta)
        if dataclasses.is_dataclass(tp):
            return self.dataclass(tp, raw, key)
        if origin is Literal:
            allowed = get_args(tp)
            if raw not in allowed:
                self.fail(key, f"expected {_type_name(tp)}, got {raw!r}")
                return allowed[0]
            return raw
        if origin is tuple:
            return self.sequence(tp, raw, key, meta)
        if origin is list:
            (item,) = get_args(tp)
            if not isinstance(raw, list):
                self.fail(key, f"expected a list, got {raw!r}")
                return []
            return [self.value(item, v, f"{key}[{i}]", meta) for i, v in enumerate(raw)]
        if origin is dict:
            _, vt = get_args(tp)
            if not isinstance(raw, dict):
                self.fail(key, f"expected a mapping, got {raw!r}")
                return {}
            return {str(k): self.value(vt, v, f"{key}.{k}", meta) for k, v in raw.items()}
        return self.scalar(tp, raw, key, meta)

    def sequence(self, tp: Any, raw: Any, key: str, meta: dict[str, Any]) -> tuple[Any, ...]:
        args = get_args(tp)
        if not isinstance(raw, list | tuple):
            self.fail(key, f"expected a list, got {raw!r}")
            return ()
        if len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(raw)
        else:
            if len(raw) != len(args):
                self.fail(key, f"expected a list of {len(args)} values, got {len(raw)}")
                return tuple(raw)
            item_types = list(args)
        return tuple(self.value(t, v, f"{key}[{i}]", meta) for i, (t, v) in enumerate(zip(item_types, raw)))

    def scalar(self, tp: Any, raw: Any, key: str, meta: dict[str, Any]) -> Any:
        if tp is bool:
            if not isinstance(raw, bool):
                self.fail(key, f"expected true or false, got {raw!r}")
            return bool(raw)
        if tp is str:
            if not isinstance(raw, str):
                self.fail(key, f"expected a string, got {raw!r}")
            return str(raw)
        if tp in (int, float):
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                self.fail(key, f"expected {_type_name(tp)}, got {raw!r}")
                return tp(0)
            if tp is int and not float(raw).is_integer():
                self.fail(key, f"expected an integer, got {raw!r}")
                return int(raw)
            number = tp(raw)
            if not math.isfinite(number):
                self.fail(key, f"expected a finite number, got {raw!r}")
                return number
            self.check_range(number, key, meta)
            return number
        raise TypeError(f"config type {tp!r} at {key} is not supported")

    def check_range(self, number: float, key: str, meta: dict[str, Any]) -> None:
        tests: list[tuple[str, Callable[[float, float], bool], str]] = [
            ("gt", lambda v, b: v > b, ">"), ("ge", lambda v, b: v >= b, ">="),
            ("lt", lambda v, b: v < b, "<"), ("le", lambda v, b: v <= b, "<="),
        ]
        for name, ok, symbol in tests:
            limit = meta.get(name)
            if limit is not None and not ok(number, limit):
                self.fail(key, f"must be {symbol} {limit:g}, got {number:g}")

    def dataclass(self, cls: type[T], raw: Any, prefix: str) -> T:
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            self.fail(prefix, f"expected a mapping, got {raw!r}")
            raw = {}
        hints = get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        for unknown in sorted(set(map(str, raw)) - set(fields)):
            hint = _closest(unknown, fields)
            self.fail(_join(prefix, unknown), "unknown key" + (f" (did you mean '{hint}'?)" if hint else ""))
        kwargs: dict[str, Any] = {}
        for name, f in fields.items():
            key = _join(prefix, name)
            if name in raw:
                kwargs[name] = self.value(hints[name], raw[name], key, dict(f.metadata))
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                self.fail(key, f"missing; expected {_type_name(hints[name])}")
                kwargs[name] = _placeholder(hints[name])
        try:
            obj = cls(**kwargs)
        except (TypeError, ValueError) as exc:  # a __post_init__ refusing the value
            self.fail(prefix, str(exc))
            return None  # type: ignore[return-value]
        check = getattr(obj, "check", None)
        if callable(check) and not self.problems:
            for sub, message in check():
                self.fail(_join(prefix, sub), message)
        return obj


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _closest(name: str, options: dict[str, Any]) -> str | None:
    import difflib

    match = difflib.get_close_matches(name, list(options), n=1, cutoff=0.6)
    return match[0] if match else None


def _placeholder(tp: Any) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return None
    if origin in (tuple, list):
        return ()
    if origin is Literal:
        return get_args(tp)[0]
    if origin is dict:
        return {}
    return {float: 0.0, int: 0, bool: False, str: ""}.get(tp)


def build(cls: type[T], data: Any, source: str = "<config>") -> T:
    """Build ``cls`` from plain data, raising ``ConfigError`` listing every problem."""
    loader = _Loader()
    obj = loader.dataclass(cls, data, "")
    if loader.problems:
        raise ConfigError(source, loader.problems)
    return obj


# libyaml's parser (in PyYAML's wheels) reads a profile about 5x faster than the pure-Python one, the same
# data from every shipped file (tests/test_config.py): load_profile('f450') 3.4 ms against 18.3 (docs/speed.md
# 12), on the critical path of every bridge's start-up. Without libyaml, the pure-Python one.
FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: str | Path) -> Any:
    """Read one YAML document, turning I/O and syntax errors into a ``ConfigError``."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(source, [ConfigProblem("", f"cannot read: {exc.strerror or exc}")]) from None
    try:
        return yaml.load(text, Loader=FAST_LOADER)
    except yaml.YAMLError:
        pass
    try:  # the pure-Python parser again, for its more precise message ("found character '\\t' ...")
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(source, [ConfigProblem("", f"not valid YAML{where}: {problem}")]) from None


def load(cls: type[T], path: str | Path) -> T:
    return build(cls, read_yaml(path), str(path))


def shipped_config_dir() -> Path:
    """Where the shipped profiles and scenarios are: the checkout's ``config/``, or, in an
    installed (non-editable) package, the copy under ``<prefix>/share/rasmc-offboard/config``."""
    checkout = Path(__file__).resolve().parents[2] / "config"
    if (checkout / "paper.yaml").is_file():
        return checkout
    return Path(sys.prefix) / "share" / "rasmc-offboard" / "config"


def resolve_profile_path(name_or_path: str) -> Path:
    """A shipped profile name (``paper``, ``f450``) or a path to a YAML file. Here, not in ``profile``,
    so that ``sitl`` can name the bridge's profile before the controllers' modules are loaded."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        return path
    return shipped_config_dir() / f"{name_or_path}.yaml"
