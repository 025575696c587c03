"""The scenario reference in Markdown, generated from the schema (docs/scenarios-reference.md)."""

from __future__ import annotations

import typing

from pydantic import BaseModel

from . import schema

SECTIONS = [("(top level)", schema.Scenario), ("[snow]", schema.Snow),
            ("[erosion]", schema.Erosion), ("[numerics]", schema.Numerics),
            ("[terrain] type = \"chute\"", schema.Chute),
            ("[terrain] type = \"dem\"", schema.DemTerrain),
            ("[[release]] type = \"box\"", schema.BoxRelease),
            ("[[release]] type = \"polygon\"", schema.PolygonRelease), ("[cover]", schema.Cover),
            ("[[obstacles]] type = \"stakes\"", schema.Stakes),
            ("[[obstacles]] type = \"board\"", schema.Board),
            ("[[obstacles]] type = \"box\"", schema.Box),
            ("[[obstacles]] type = \"wall\"", schema.Wall),
            ("[[obstacles]] type = \"mesh\"", schema.Mesh), ("[output]", schema.Output)]


def _range(info) -> str:
    parts = []
    for m in info.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{sym} {v:g}")
        if getattr(m, "pattern", None):
            parts.append(f"matches `{m.pattern}`")
    return ", ".join(parts)


def _type(annotation) -> str:
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return " \\| ".join(f"`{a!r}`" for a in typing.get_args(annotation))
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    text = getattr(annotation, "__name__", None) or str(annotation)
    return text.replace("typing.", "").replace("snowmps.scenario.schema.", "").replace("|", "\\|")


def markdown() -> str:
    lines = ["# Scenario reference", "",
             "Generated from `src/snowmps/scenario/schema.py` by `snowmps schema --markdown`; "
             "do not edit by hand. Unknown keys are errors. Lengths in metres, angles in "
             "degrees, times in seconds (the unit is in each name).", ""]
    for title, model in SECTIONS:
        lines += [f"## {title}", "", " ".join((model.__doc__ or "").split()), "",
                  "| key | type | default | valid | meaning |", "|---|---|---|---|---|"]
        for name, info in model.model_fields.items():
            default = "required" if info.is_required() else repr(info.get_default(
                call_default_factory=True))
            if isinstance(info.get_default(call_default_factory=True), BaseModel):
                default = "(table defaults)"
            lines.append(f"| `{name}` | {_type(info.annotation)} | {default} | "
                         f"{_range(info)} | {info.description or ''} |")
        lines.append("")
    return "\n".join(lines)
