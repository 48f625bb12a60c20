"""Read a scenario file: YAML -> :class:`Scenario`, every failure a :class:`ScenarioError`.

Messages name the file and, where it can be found, the line of the offending value:

    invalid scenario scenarios/x.yaml:14: events[1].bus: Input should be less than or equal to 14; received 15
    invalid scenario scenarios/x.yaml:3: system.swiches: unknown key 'swiches'; did you mean 'switches'?
      (valid keys: ...)
    scenarios/x.yaml:15:7: YAML syntax error: expected ',' or ']', but got ':' (line 15, column 7)
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import re
import stat
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from rlspaace.errors import ScenarioError
from rlspaace.scenario.schema import Scenario, ScenarioConsistencyError

__all__ = [
    "load_scenario",
    "parse_scenario",
    "scenario_json_schema",
    "read_scenario_text",
    "MAX_SCENARIO_BYTES",
    "MAX_YAML_NODES",
]

#: largest scenario file read, bytes (the shipped cases are below 6 kB); checked before reading
MAX_SCENARIO_BYTES = 1 << 20
#: most YAML nodes a scenario may hold, counting every alias as the copy it expands to
#: (checked on the node graph, before any value is built: a 1 kB alias bomb expands to 10^9)
MAX_YAML_NODES = 50_000


# --------------------------------------------------------------------------------------
# YAML
# --------------------------------------------------------------------------------------


class _DuplicateKey(yaml.MarkedYAMLError):
    pass


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys (PyYAML would silently keep the last)."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, yaml.Node] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise _DuplicateKey(None, None, f"unhashable mapping key {key!r}", key_node.start_mark) from None
        if key in seen:
            raise _DuplicateKey(
                "while constructing a mapping",
                seen[key].start_mark,
                f"duplicate key {key!r}",
                key_node.start_mark,
            )
        seen[key] = key_node
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2 floats: PyYAML (YAML 1.1) reads `1e-5` (no dot) as a string, and the models are
# strict (a string is not a number), so resolve it as the float every reader means
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def yaml_node_count(root: yaml.Node, limit: int) -> int:
    """Node count of ``root`` with every alias expanded (memoised on the shared nodes), or
    ``limit + 1`` as soon as it is exceeded."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = []
        if not done:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
            continue
        size = 1 + sum(sizes.get(id(c), 0) for c in children)
        if size > limit:
            return limit + 1
        sizes[id(node)] = size
    return sizes.get(id(root), 0)


def _parse_yaml(text: str, where: str) -> tuple[Any, yaml.Node | None]:
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None and yaml_node_count(node, MAX_YAML_NODES) > MAX_YAML_NODES:
            raise ScenarioError(
                f"{where}: more than {MAX_YAML_NODES} YAML nodes (counting each alias as the copy it expands to); "
                "a scenario is far smaller: is this a YAML alias bomb?"
            )
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or str(exc)
        if mark is not None:
            raise ScenarioError(
                f"{where}:{mark.line + 1}:{mark.column + 1}: YAML syntax error: {problem}"
                f" (line {mark.line + 1}, column {mark.column + 1})"
            ) from None
        raise ScenarioError(f"{where}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{where}: YAML error: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: YAML nested too deeply to be a scenario") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise ScenarioError(f"{where}: a scenario must be a YAML mapping of keys to values, received {kind}")
    return data, node


# --------------------------------------------------------------------------------------
# Error locations -> readable paths, valid names, YAML lines
# --------------------------------------------------------------------------------------


def _unwrap(ann: Any) -> Any:
    """Strip Annotated and Optional."""
    while True:
        origin = get_origin(ann)
        if origin is typing.Annotated:
            ann = get_args(ann)[0]
            continue
        if origin in (Union, types.UnionType):
            args = [a for a in get_args(ann) if a is not type(None)]
            if len(args) == 1:
                ann = args[0]
                continue
        return ann


def _union_members(ann: Any) -> list[type[BaseModel]]:
    if get_origin(ann) in (Union, types.UnionType):
        return [a for a in get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]
    return []


def _field_for(model: type[BaseModel], key: Any):
    for name, info in model.model_fields.items():
        if key == name or key == info.alias:
            return name, info
    return None, None


def _input_names(model: type[BaseModel]) -> list[str]:
    return [info.alias or name for name, info in model.model_fields.items()]


class _Located:
    def __init__(self, path: str, ann: Any, parent_model: type[BaseModel] | None, yaml_keys: list):
        self.path = path
        self.ann = ann  # annotation of the value at the location (None if unknown)
        self.parent_model = parent_model  # model containing the last key
        self.yaml_keys = yaml_keys  # raw keys for finding the YAML node


def _locate(loc: tuple) -> _Located:
    ann: Any = Scenario
    path = ""
    parent: type[BaseModel] | None = None
    keys: list = []
    for elt in loc:
        ann = _unwrap(ann) if ann is not None else None
        if elt == "[key]":
            continue
        members = _union_members(ann) if ann is not None else []
        if members and isinstance(elt, str):
            # discriminated union: pydantic puts the tag in the location; skip it
            for m in members:
                tag = m.model_fields.get("kind")
                if tag is not None and elt in get_args(tag.annotation):
                    ann = m
                    break
            else:
                ann = None
            continue
        keys.append(elt)
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            parent = ann
            name, info = _field_for(ann, elt)
            path += f".{elt}" if path else str(elt)
            ann = info.annotation if info is not None else None
        elif ann is not None and get_origin(ann) in (list, tuple) and isinstance(elt, int):
            path += f"[{elt}]"
            args = get_args(ann)
            ann = args[0] if args and get_origin(ann) is list else (args[elt] if elt < len(args) else None)
        elif ann is not None and get_origin(ann) is dict:
            path += f"[{elt!r}]" if isinstance(elt, str) else f"[{elt}]"
            ann = get_args(ann)[1]
        else:
            path += f"[{elt!r}]" if isinstance(elt, str) and path else (f".{elt}" if path else str(elt))
            ann = None
    return _Located(path or "(top level)", _unwrap(ann) if ann is not None else None, parent, keys)


def _yaml_line(node: yaml.Node | None, keys: list) -> int | None:
    """1-based line of the deepest YAML node reachable along ``keys``."""
    line = None
    for key in keys:
        if node is None:
            break
        if isinstance(node, yaml.MappingNode):
            nxt = None
            for k, v in node.value:
                if k.value == str(key):
                    line = k.start_mark.line + 1
                    nxt = v
                    break
            node = nxt
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and 0 <= key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _suggest(value: Any, valid: list[str]) -> str:
    if not isinstance(value, str) or not valid:
        return ""
    close = difflib.get_close_matches(value, valid, n=1, cutoff=0.5)
    if not close:
        close = difflib.get_close_matches(value.lower(), [v.lower() for v in valid], n=1, cutoff=0.5)
        close = [v for v in valid if v.lower() in close][:1]
    return f"; did you mean {close[0]!r}?" if close else ""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _format_error(err: dict, node: yaml.Node | None) -> tuple[int | None, str]:
    loc = tuple(err.get("loc", ()))
    typ = err.get("type", "")
    located = _locate(loc)
    line = _yaml_line(node, located.yaml_keys)
    received = err.get("input")
    if typ == "extra_forbidden":
        valid = _input_names(located.parent_model) if located.parent_model else []
        key = loc[-1] if loc else received
        msg = f"unknown key {key!r}{_suggest(key, valid)}"
        if valid:
            msg += f" (valid keys: {', '.join(valid)})"
        return line, f"{located.path}: {msg}"
    if typ == "missing":
        return line, f"{located.path}: required field missing"
    if typ in ("union_tag_invalid", "union_tag_not_found"):
        ctx = err.get("ctx", {}) or {}
        tags = [t.strip().strip("'") for t in str(ctx.get("expected_tags", "")).split(",") if t.strip()]
        disc = str(ctx.get("discriminator", "kind")).strip("'")
        if typ == "union_tag_not_found":
            return line, f"{located.path}: missing '{disc}' (expected one of {tags})"
        tag = ctx.get("tag")
        return line, (f"{located.path}.{disc}: unknown {disc} {tag!r}{_suggest(tag, tags)} (expected one of {tags})")
    msg = err.get("msg", "invalid value")
    if typ == "value_error":
        msg = msg.removeprefix("Value error, ")
        field, sep, rest = msg.partition(": ")
        model = located.ann
        keys = _path_keys(field) if sep and " " not in field else []
        if keys and isinstance(model, type) and issubclass(model, BaseModel) and keys[0] in _input_names(model):
            sub = _locate(loc + tuple(keys))
            return _yaml_line(node, sub.yaml_keys) or line, f"{sub.path}: {rest}"
        return line, f"{located.path}: {msg}"
    suggestion = ""
    ann = located.ann
    if typ in ("literal_error", "enum") and get_origin(ann) is Literal:
        suggestion = _suggest(received, [str(a) for a in get_args(ann)])
    hint = ""
    if isinstance(received, bool) and typ == "literal_error":
        hint = " (YAML reads unquoted yes/no/on/off/true/false as booleans; quote the value)"
    return line, f"{located.path}: {msg}; received {_short(received)}{suggestion}{hint}"


def _consistency_lines(exc: ScenarioConsistencyError, node: yaml.Node | None) -> list[tuple[int | None, str]]:
    return [(_yaml_line(node, _path_keys(path)), f"{path}: {message}") for path, message in exc.issues]


def _path_keys(path: str) -> list:
    keys: list = []
    for part in path.replace("]", "").replace("[", ".").split("."):
        if part == "":
            continue
        keys.append(int(part) if part.isdigit() else part)
    return keys


def _raise_validation(where: str, lines: list[tuple[int | None, str]]) -> typing.NoReturn:
    rendered = [f"{where}:{ln}: {m}" if ln else f"{where}: {m}" for ln, m in lines]
    if len(rendered) == 1:
        raise ScenarioError(f"invalid scenario {rendered[0]}")
    raise ScenarioError(f"invalid scenario {where} ({len(rendered)} problems):\n  " + "\n  ".join(rendered))


# --------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------


def parse_scenario(text: str, where: str = "<scenario>") -> Scenario:
    """Validate scenario YAML text; ``where`` names the source in messages."""
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"{where}: {size} bytes, above the scenario file limit of {MAX_SCENARIO_BYTES} bytes")
    data, node = _parse_yaml(text, where)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        lines = [_format_error(e, node) for e in exc.errors(include_url=False)]
        _raise_validation(where, lines)
    except ScenarioConsistencyError as exc:  # cross-field rules of Scenario: top-level paths
        _raise_validation(where, _consistency_lines(exc, node))
    scenario._source_text = text
    scenario._source_sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
    scenario._source_path = where
    return scenario


def read_scenario_text(path: str | Path) -> tuple[str, bytes]:
    """The text (and raw bytes) of a scenario file, read with bounds: a regular file (a FIFO
    or a device such as /dev/zero is refused before it is read) of at most
    :data:`MAX_SCENARIO_BYTES`, UTF-8. Raises :class:`ScenarioError` naming the file."""
    p = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below)
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{p}: is a directory, expected a scenario YAML file") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ScenarioError(f"{p}: is a directory, expected a scenario YAML file")
        if not stat.S_ISREG(st.st_mode):
            raise ScenarioError(
                f"{p}: not a regular file (a pipe, socket or device); a scenario must be a YAML file on disk"
            )
        if st.st_size > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"{p}: {st.st_size} bytes, above the scenario file limit of "
                f"{MAX_SCENARIO_BYTES} bytes ({MAX_SCENARIO_BYTES >> 10} KiB)"
            )
        chunks, total = [], 0
        while True:  # the file may grow after fstat: never read past the limit
            chunk = os.read(fd, MAX_SCENARIO_BYTES + 1 - total)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > MAX_SCENARIO_BYTES:
                raise ScenarioError(f"{p}: more than the scenario file limit of {MAX_SCENARIO_BYTES} bytes")
        raw = b"".join(chunks)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    try:
        return raw.decode("utf-8"), raw
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start})") from None


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (bounded: :func:`read_scenario_text`). Raises
    :class:`ScenarioError` naming the file."""
    text, raw = read_scenario_text(path)
    scenario = parse_scenario(text, str(Path(path)))
    scenario._source_sha256 = hashlib.sha256(raw).hexdigest()
    return scenario


def scenario_json_schema() -> dict:
    """JSON Schema of the scenario format (input names, i.e. aliases), for editors."""
    schema = Scenario.model_json_schema(by_alias=True, mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema.setdefault("title", "rlspaace scenario")
    return schema


def scenario_json_schema_text() -> str:
    return json.dumps(scenario_json_schema(), indent=2, sort_keys=True)
