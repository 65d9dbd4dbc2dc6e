"""Plain builtins (a scenario's dict) as TOML text: tables, arrays of tables, scalars.

Enough for :func:`common.config.scenario_to_dict`'s output: ``None`` fields are left out
(TOML has no null; every nullable scenario field defaults to None), floats are written in
``repr`` form so they read back bit for bit.
"""

from __future__ import annotations

import json
import math


def _scalar(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_scalar(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{k} = {_scalar(v)}" for k, v in value.items() if v is not None)
        return "{ " + ", ".join(items) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _is_table_array(value: object) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def dumps(data: dict, _prefix: str = "") -> str:
    """TOML text of ``data`` (nested dicts become tables, lists of dicts arrays of tables)."""
    lines: list[str] = []
    nested: list[tuple[str, object]] = []
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, dict) or _is_table_array(value):
            nested.append((key, value))
        else:
            lines.append(f"{key} = {_scalar(value)}")
    for key, value in nested:
        name = f"{_prefix}{key}"
        if isinstance(value, dict):
            lines += ["", f"[{name}]", dumps(value, f"{name}.").strip("\n")]
        else:
            for item in value:
                lines += ["", f"[[{name}]]", dumps(item, f"{name}.").strip("\n")]
    return "\n".join(line for line in lines) + "\n"
