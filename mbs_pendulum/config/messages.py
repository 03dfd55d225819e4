"""Pydantic validation errors as one ``ConfigError`` naming the dotted field path."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from ..errors import ConfigError


def _loc(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for p in loc:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        elif p in ("none", "square", "sine", "recorded") and parts and parts[-1] == "forcing":
            continue  # the discriminated union's tag is not a field
        elif p in ("angle_stop", "line", "slot") and parts and parts[-1].startswith("["):
            continue  # the limiter union's tag
        else:
            parts.append(("." if parts else "") + str(p))
    return "".join(parts) or "(top level)"


def _from_validation(exc: ValidationError, source: str | None) -> ConfigError:
    e = exc.errors()[0]
    loc = tuple(e["loc"])
    msg = e["msg"]
    if e["type"] == "value_error":
        # model validators raise "field: message" to point below the model they check
        msg = msg.removeprefix("Value error, ")
        head, sep, tail = msg.partition(": ")
        if sep and head.isidentifier():
            loc, msg = loc + (head,), tail
    field = _loc(loc)
    if e["type"] == "value_error":
        pass
    elif e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif e["type"] == "missing":
        msg = "missing required field"
    elif "input" in e and e["type"] not in ("union_tag_invalid",):
        msg = f"{msg} (got {e['input']!r})"[:200]
    more = len(exc.errors()) - 1
    if more:
        msg += f" (and {more} more error{'s' if more > 1 else ''})"
    return ConfigError(field, msg, source)
