"""Writing a scenario as TOML (the standard library reads TOML but does not write it).

Each member's resolved scenario is written as ``scenario.toml`` in its folder, so that
``snowmps run members/ID/scenario.toml`` reproduces the member. Only what a scenario holds is
supported: tables, lists, strings, booleans, integers and floats. Floats are written with
``repr``, the shortest text that reads back to the same double, so the file gives the member's
values bit for bit.
"""

from __future__ import annotations

import json
import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):  # before int: bool is an int
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON string escapes are valid TOML
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps(data: dict, header: str = "") -> str:
    """TOML text for ``data``: top-level values, then a [table] per dict and an [[array]] per
    list of dicts (deeper levels inline)."""
    lines = [f"# {line}" for line in header.splitlines()]
    tables = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append(["", f"[{_key(k)}]"] + [f"{_key(a)} = {_value(b)}"
                                                  for a, b in v.items()])
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                tables.append(["", f"[[{_key(k)}]]"] + [f"{_key(a)} = {_value(b)}"
                                                        for a, b in item.items()])
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for t in tables:
        lines.extend(t)
    return "\n".join(lines) + "\n"
