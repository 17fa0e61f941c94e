"""Safe YAML loading and small validators that name the file and the field at fault."""

from __future__ import annotations

import re
import reprlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ffplanner.errors import ConfigError

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxlevel = 3


def short(value: Any, limit: int = 80, *, text: bool = False) -> str:
    """A bounded ``repr`` of ``value`` (``str`` of it with ``text`` or for an exception) for
    an error message: a huge value echoed back would bury the message."""
    out = str(value) if text or isinstance(value, BaseException) else _REPR.repr(value)
    return out if len(out) <= limit else out[: limit - 3] + "..."


class _DuplicateKey(yaml.MarkedYAMLError):
    """A mapping that names the same key twice (YAML would keep the last silently)."""


class _Alias(yaml.MarkedYAMLError):
    """An alias (``*name``): one line can expand to a billion items (an alias bomb)."""


#: largest YAML file read [bytes]; robot and task files are a few kilobytes
MAX_YAML_BYTES = 1 << 20


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys in a mapping and aliases, and reads
    ``2e-1`` as a number (YAML 1.1 wants ``2.0e-1`` and reads ``2e-1`` as a string)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Alias(
                None,
                None,
                f"alias '*{event.anchor}' refused: aliases can expand a "
                "small file into an enormous one; write the value out",
                event.start_mark,
            )
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:  # unhashable key: the base class reports it
                break
            if dup:
                raise _DuplicateKey(
                    None,
                    None,
                    f"duplicate key '{key}' (first at line {seen[key].line + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping safely (no object construction, no duplicate keys, no aliases,
    at most :data:`MAX_YAML_BYTES`).

    Raises:
        ConfigError: the file is missing, too large, not YAML, has a key twice in one
            mapping or an alias, or is not a mapping at the top.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_YAML_BYTES + 1)
        if len(raw) > MAX_YAML_BYTES:
            raise ConfigError(
                f"the file is larger than {MAX_YAML_BYTES} bytes",
                file=path,
                expected="a system or task file of a few kilobytes",
            )
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the file: {short(exc)}", file=path) from None
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = short(getattr(exc, "problem", None) or str(exc).splitlines()[0], 200, text=True)
        raise ConfigError(f"malformed YAML{where}: {problem}", file=path) from None
    except RecursionError:
        raise ConfigError("malformed YAML: nesting too deep", file=path) from None
    if not isinstance(data, dict):
        raise ConfigError("the top level must be a mapping", file=path, expected="key: value pairs")
    return data


class Section:
    """A view on one mapping of a config file that knows its file and dotted path."""

    def __init__(self, data: Any, file: Any, path: str = "") -> None:
        if not isinstance(data, Mapping):
            raise ConfigError("must be a mapping", file=file, field=path or None, expected="key: value pairs")
        self.data = data
        self.file = file
        self.path = path

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str | None, message: str, expected: str | None = None) -> ConfigError:
        return ConfigError(
            message, file=self.file, field=self.field(key) if key else self.path or None, expected=expected
        )

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        return [str(k) for k in self.data]

    def check_keys(self, allowed: Sequence[str]) -> None:
        for key in self.data:
            if key not in allowed:
                raise self.error(str(key), "unknown key", expected="one of " + ", ".join(allowed))

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise self.error(key, "missing")
            return default
        return self.data[key]

    def section(self, key: str, default: Any = ...) -> Section:
        value = self.raw(key, default)
        return Section(value, self.file, self.field(key))

    def number(
        self,
        key: str,
        default: Any = ...,
        *,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
        integer: bool = False,
    ) -> float:
        value = self.raw(key, default)
        return check_number(
            value, self.file, self.field(key), low=low, high=high, low_open=low_open, integer=integer
        )

    def string(self, key: str, default: Any = ..., choices: Sequence[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"got {short(value)}", expected="a string")
        if choices is not None and value not in choices:
            raise self.error(key, f"got {short(value)}", expected="one of " + ", ".join(choices))
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"got {short(value)}", expected="true or false")
        return value

    def vector(self, key: str, default: Any = ..., size: int | None = None) -> list[float]:
        value = self.raw(key, default)
        return check_vector(value, self.file, self.field(key), size=size)

    def strings(self, key: str, default: Any = ...) -> list[str]:
        value = self.raw(key, default)
        if (
            isinstance(value, str)
            or not isinstance(value, Sequence)
            or not all(isinstance(v, str) for v in value)
        ):
            raise self.error(key, f"got {short(value)}", expected="a list of names")
        return list(value)


#: largest magnitude of any number in a system or task file: beyond it products of a few
#: of them (forces, squared lengths, 1/h^2) overflow double precision
MAX_MAGNITUDE = 1e12


def check_number(
    value: Any,
    file: Any,
    field: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    integer: bool = False,
) -> float:
    """Validate a finite number (optionally an integer) within ``[low, high]`` and of
    magnitude at most :data:`MAX_MAGNITUDE`."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    want = "an integer" if integer else "a number"
    if low is not None and high is not None:
        want += f" in [{low}, {high}]"
    elif low is not None:
        want += f" {'>' if low_open else '>='} {low}"
    if ok and not abs(value) <= MAX_MAGNITUDE:  # also NaN; compared before float(): 10**400
        raise ConfigError(
            f"got {short(value)}",
            file=file,
            field=field,
            expected=f"{want} of magnitude at most {MAX_MAGNITUDE:g}",
        )
    if integer:
        ok = ok and float(value).is_integer()
    if not ok:
        raise ConfigError(f"got {short(value)}", file=file, field=field, expected=want)
    if low is not None and (value < low or (low_open and value == low)):
        raise ConfigError(f"got {short(value)}", file=file, field=field, expected=want)
    if high is not None and value > high:
        raise ConfigError(f"got {short(value)}", file=file, field=field, expected=want)
    return int(value) if integer else float(value)


def check_vector(value: Any, file: Any, field: str, size: int | None = None) -> list[float]:
    """Validate a list of finite numbers (of a given size)."""
    want = f"a list of {size} numbers" if size is not None else "a list of numbers"
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ConfigError(f"got {short(value)}", file=file, field=field, expected=want)
    out = [check_number(v, file, f"{field}[{i}]") for i, v in enumerate(value)]
    if size is not None and len(out) != size:
        raise ConfigError(f"got {len(out)} values", file=file, field=field, expected=want)
    return out
