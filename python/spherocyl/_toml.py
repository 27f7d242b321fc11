"""Reading and writing the two-level TOML of spherocyl configurations."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib as _tomllib
else:  # pragma: no cover
    import tomli as _tomllib


def loads(text: str) -> dict[str, Any]:
    """Parses TOML text."""
    return _tomllib.loads(text)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            return {True: "inf", False: "-inf"}[v > 0] if math.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "__fspath__"):
        return json.dumps(str(v))
    raise TypeError(f"cannot write {v!r} ({type(v).__name__}) as a TOML value")


def dumps(config: dict[str, Any]) -> str:
    """Writes a configuration: top-level tables of scalars (lists, and inline tables of them)."""
    out = []
    for table, keys in config.items():
        if not isinstance(keys, dict):
            raise TypeError(f"configuration table `{table}` must be a dict, got {keys!r}")
        out.append(f"[{table}]")
        for k, v in keys.items():
            out.append(f"{k} = {_value(v)}")
        out.append("")
    return "\n".join(out)
