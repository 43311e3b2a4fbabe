"""Reading pipeline config files: YAML, TOML or JSON, plain data only, ``--set`` overrides.

A config must be plain data (:func:`check_plain`): mappings with string keys, lists,
strings, booleans, null, finite numbers and integers of at most :data:`MAX_INT_BITS`
bits, nested at most :data:`MAX_DEPTH` deep and at most :data:`MAX_VALUES` values once
YAML aliases are expanded. Anything else (dates, sets, binary, recursive aliases, a
billion laughs) is refused at its path with exit code 2, in bounded time and memory.
Validation against the registered plugins is :mod:`hjvision.config`'s.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import yaml

from hjvision.errors import InputError

MAX_DEPTH = 32
MAX_VALUES = 200_000
MAX_INT_BITS = 256


# ------------------------------------------------------------------ plain data


def check_plain(data: Any, source: str | None = None) -> None:
    """Refuse config values that are not plain, finite, bounded JSON-like data."""
    count = 0
    head = f"{source}: " if source else ""

    def fail(where: str, message: str, hint: str | None = None):
        raise InputError(f"{head}{where or 'config'}: {message}", hint=hint)

    def walk(node: Any, where: str, depth: int, ancestors: frozenset) -> None:
        nonlocal count
        count += 1
        if count > MAX_VALUES:
            fail(where, f"the config holds more than {MAX_VALUES} values (YAML aliases "
                        f"expanding into a huge document?)")
        if depth > MAX_DEPTH:
            fail(where, f"nested more than {MAX_DEPTH} levels deep")
        if node is None or isinstance(node, (bool, str)):
            return
        if isinstance(node, int):
            if node.bit_length() > MAX_INT_BITS:
                fail(where, f"an integer of {node.bit_length()} bits is too large")
            return
        if isinstance(node, float):
            if node != node or node in (float("inf"), float("-inf")):
                fail(where, f"{node} is not a finite number",
                     hint="parameters must be finite numbers")
            return
        if isinstance(node, (dict, list)):
            if id(node) in ancestors:
                fail(where, "a recursive YAML alias (the value contains itself)")
            inner = ancestors | {id(node)}
            if isinstance(node, dict):
                for key, value in node.items():
                    if not isinstance(key, str):
                        fail(where, f"the key {_short(key)} is not a string",
                             hint="quote keys in YAML")
                    walk(value, f"{where}.{key}" if where else key, depth + 1, inner)
            else:
                for index, value in enumerate(node):
                    walk(value, f"{where}[{index}]", depth + 1, inner)
            return
        fail(where, f"a value of type {type(node).__name__} ({_short(node)}) is not "
                    f"allowed in a config",
             hint="use strings, numbers, booleans, lists and mappings (quote dates)")

    walk(data, "", 0, frozenset())


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ------------------------------------------------------------------ loading files


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a YAML, TOML or JSON pipeline config into a dict."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"config file {str(path)!r} does not exist",
                         hint="check the path (relative paths start at the current folder)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"config file {str(path)!r} cannot be read: {exc}") from None
    suffix = path.suffix.lower()
    try:
        if suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text)
        elif suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise InputError(f"config file {str(path)!r} has an unknown format {suffix!r}",
                             hint="use .yaml, .yml, .toml or .json")
    except (yaml.YAMLError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"config file {str(path)!r} is not valid {suffix[1:].upper()}: "
                         f"{exc}") from None
    except RecursionError:
        raise InputError(f"config file {str(path)!r} is nested too deeply",
                         hint=f"configs are at most {MAX_DEPTH} levels deep") from None
    except (ValueError, OverflowError) as exc:  # e.g. integers of thousands of digits
        raise InputError(f"config file {str(path)!r} holds a value that cannot be read: "
                         f"{exc}") from None
    if isinstance(data, dict):
        check_plain(data, str(path))
    if not isinstance(data, dict):
        raise InputError(f"config file {str(path)!r} must hold a mapping at the top level, "
                         f"found {type(data).__name__}",
                         hint="start with 'version: 1', 'name: ...' and 'steps: [...]'")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key=value`` overrides; keys are dotted paths (``steps.0.shape``), values YAML."""
    if not isinstance(data, dict):
        raise InputError(f"a config must be a mapping, got {type(data).__name__}")
    check_plain(data)
    data = json.loads(json.dumps(data))  # a deep copy made of plain containers
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise InputError(f"--set {item!r} is not of the form key=value",
                             hint="e.g. --set steps.0.shape=[128,128]")
        value = _override_value(key, raw)
        parts = key.replace("[", ".").replace("]", "").split(".")
        node: Any = data
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            if isinstance(node, list):
                try:
                    index = int(part)
                    node[index]  # noqa: B018 - checks the index exists
                except (ValueError, IndexError):
                    raise InputError(f"--set {key!r}: {part!r} is not an index of a list "
                                     f"of {len(node)} items") from None
                if last:
                    node[index] = value
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    node = node.setdefault(part, {})
            else:
                raise InputError(f"--set {key!r}: {'.'.join(parts[:depth])!r} is not a "
                                 f"mapping or a list")
    check_plain(data, "after --set")
    return data


def _override_value(key: str, raw: str) -> Any:
    """The YAML value of ``--set key=raw``, as plain data."""
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        hint = ("quote it: --set 'KEY=\"*.png\"' (a value starting with * is a YAML alias)"
                if raw.lstrip().startswith(("*", "&", "!")) else
                "the value is YAML: e.g. [128, 128], 0.5, true or a quoted string")
        problem = str(exc).strip().splitlines()[0]
        raise InputError(f"--set {key}: the value {raw!r} is not valid YAML ({problem})",
                         hint=hint) from None
    except (RecursionError, ValueError, OverflowError) as exc:
        raise InputError(f"--set {key}: the value {raw[:60]!r} cannot be read: "
                         f"{type(exc).__name__}") from None
    check_plain({key: value}, "--set")
    return value
