"""The scenario reference in Markdown, generated from the models (docs/scenario_format.md
holds it between markers; a test keeps the file equal to this output)."""

from __future__ import annotations

import types
import typing
from typing import Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

BEGIN = "<!-- BEGIN GENERATED REFERENCE (rlspaace schema --markdown) -->"
END = "<!-- END GENERATED REFERENCE -->"


def _type_name(ann: Any) -> str:
    origin = get_origin(ann)
    if origin is typing.Annotated:
        return _type_name(get_args(ann)[0])
    if origin in (Union, types.UnionType):
        args = get_args(ann)
        disc = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if len(disc) > 1:
            return " \\| ".join(_kind(a) for a in disc)
        return " \\| ".join(_type_name(a) for a in args)
    if origin is Literal:
        return " \\| ".join(f"`{a}`" for a in get_args(ann))
    if origin in (list, tuple, dict):
        inner = ", ".join(_type_name(a) for a in get_args(ann))
        return f"{origin.__name__}[{inner}]"
    if ann is type(None):
        return "null"
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return f"[{ann.__name__}](#{ann.__name__.lower()})"
    return getattr(ann, "__name__", str(ann))


def _kind(model: type[BaseModel]) -> str:
    tag = get_args(model.model_fields["kind"].annotation)[0] if "kind" in model.model_fields else model.__name__
    return f"[{tag}](#{model.__name__.lower()})"


def _default(info) -> str:
    if info.is_required():
        return "**required**"
    if info.default_factory is not None:
        value = info.default_factory()
        if isinstance(value, BaseModel):
            return "(defaults below)"
        return f"`{value!r}`" if value not in ({}, []) else f"`{value!r}`"
    if info.default is PydanticUndefined:
        return ""
    return f"`{info.default!r}`"


def _models(root: type[BaseModel]) -> list[type[BaseModel]]:
    seen: list[type[BaseModel]] = []

    def visit(ann: Any) -> None:
        origin = get_origin(ann)
        if origin is not None:
            for a in get_args(ann):
                visit(a)
            return
        if isinstance(ann, type) and issubclass(ann, BaseModel) and ann not in seen:
            seen.append(ann)
            for info in ann.model_fields.values():
                visit(info.annotation)

    visit(root)
    return seen


def markdown_reference() -> str:
    from rlspaace.scenario.schema import Scenario

    out = [BEGIN, ""]
    for model in _models(Scenario):
        out += [f"### {model.__name__}", ""]
        doc = (model.__doc__ or "").strip().splitlines()
        if doc and not doc[0].startswith("Usage docs"):
            out += [doc[0], ""]
        out += ["| key | type | default | meaning |", "|---|---|---|---|"]
        for name, info in model.model_fields.items():
            key = info.alias or name
            desc = (info.description or "").replace("|", "\\|").replace("\n", " ")
            out.append(f"| `{key}` | {_type_name(info.annotation)} | {_default(info)} | {desc} |")
        out.append("")
    out.append(END)
    return "\n".join(out) + "\n"
