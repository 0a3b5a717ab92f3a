"""One reading path for every text input file (mission, profile, plan): bytes, UTF-8, YAML/JSON.

Every failure is an InputError naming the file: unreadable, too large, not UTF-8, not valid
YAML/JSON, a duplicate key (with its path and line), a document that is not a mapping.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from sarplan.errors import InputError
from sarplan.limits import MAX_INPUT_FILE_BYTES

__all__ = ["read_text_file", "load_yaml", "load_json"]


def read_text_file(path: str | Path, what: str, max_bytes: int = MAX_INPUT_FILE_BYTES) -> str:
    """The text of ``path``, strictly UTF-8 (a leading BOM is dropped); InputError naming the file."""
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError(f"{path}: cannot read {what}: it is a folder")
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise InputError(f"{path}: {what} is larger than {max_bytes:,} bytes; sarplan does not read it")
    try:
        text = data.decode("utf-8")
        if "\x00" in text:  # valid UTF-8, but no text file holds NUL (UTF-16 of ASCII does)
            raise UnicodeDecodeError("utf-8", data, text.index("\x00"), text.index("\x00") + 1, "NUL")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: {what} is not UTF-8 text ({_encoding_hint(data, exc)}); save it as UTF-8") from None
    return text[1:] if text.startswith("\ufeff") else text


def _encoding_hint(data: bytes, exc: UnicodeDecodeError) -> str:
    if data[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in data[:64]:
        return "it looks like UTF-16" if data[:4] not in (b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff") else "it looks like UTF-32"
    return f"byte 0x{data[exc.start]:02x} at offset {exc.start} is not valid UTF-8"


# YAML 1.1 (PyYAML) reads 1e-3 and 1E6 as strings; YAML 1.2 and JSON read them as numbers.
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-3`` as a number (as YAML 1.2 does)."""


_Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
for _first in list(_Loader.yaml_implicit_resolvers):
    _Loader.yaml_implicit_resolvers[_first] = [
        r for r in _Loader.yaml_implicit_resolvers[_first] if r[0] != "tag:yaml.org,2002:float"
    ]
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))

_MERGE = "tag:yaml.org,2002:merge"


def load_yaml(path: str | Path, what: str) -> dict:
    """A YAML file as a mapping; InputError on bad text, bad YAML, duplicate keys or a non-mapping."""
    text = read_text_file(path, what)
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is None:
            raise InputError(f"{path}: {what} is empty; it must be a YAML mapping of fields")
        _check_duplicate_keys(node, str(path))
        data = loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML: {_yaml_problem(exc)}") from None
    except (ValueError, OverflowError) as exc:  # a scalar YAML resolves but cannot build, e.g. 2026-13-45
        raise InputError(f"{path}: not valid YAML: a value cannot be read ({exc}); quote it if it is text") from None
    except RecursionError:
        raise InputError(f"{path}: {what} is nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(data, dict):
        raise InputError(f"{path}: {what} must be a YAML mapping of fields, not a {_kind(data)}")
    return data


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    context = getattr(exc, "context", None)
    return f"{where}{problem}" + (f" ({context})" if context else "")


def _check_duplicate_keys(root: yaml.Node, source: str) -> None:
    """InputError naming the first key given twice in one mapping (its path and both lines)."""
    stack: list[tuple[yaml.Node, str]] = [(root, "")]
    seen_nodes: set[int] = set()
    while stack:
        node, where = stack.pop()
        if id(node) in seen_nodes:  # an alias: checked once (keeps 'billion laughs' linear)
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, f"{where}{i}.") for i, child in enumerate(node.value))
        elif isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for key_node, value_node in node.value:
                if key_node.tag == _MERGE or not isinstance(key_node, yaml.ScalarNode):
                    stack.append((value_node, where))
                    continue
                key, line = key_node.value, key_node.start_mark.line + 1
                if key in first:
                    raise InputError(
                        f"{source}: field '{where}{key}': duplicate key on line {line} "
                        f"(first given on line {first[key]}); give each field once"
                    )
                first[key] = line
                stack.append((value_node, f"{where}{key}."))


def _kind(data) -> str:
    return {list: "list", str: "text", int: "number", float: "number", bool: "boolean"}.get(type(data), type(data).__name__)


def load_json(path: str | Path, what: str, max_bytes: int = MAX_INPUT_FILE_BYTES) -> dict:
    """A JSON file as a mapping; NaN/Infinity, duplicate keys and non-mappings are InputErrors."""
    text = read_text_file(path, what, max_bytes)
    try:
        data = json.loads(text, parse_constant=_no_constant, object_pairs_hook=unique_pairs)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON: {exc}") from None
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: {what} is nested too deeply") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: {what} must be a JSON object, not a {_kind(data)}")
    return data


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def unique_pairs(pairs: list[tuple[str, object]]) -> dict:
    """``json`` object hook: a mapping, ValueError on a key given twice."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out
