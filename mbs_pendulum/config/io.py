"""Reading configs: YAML files and bundled presets, dotted-path overrides (``--set``).

A name is a bundled preset (``mbs_pendulum/presets/<name>.yaml``) unless a *file* of that
name exists; a folder of that name does not hide the preset.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import yaml

from .. import strict_yaml
from ..errors import ConfigError
from ..presets import resolve
from .build import ChainConfig, build_config

PRESETS = ("a1", "b1", "c1")
#: bundled examples with rigid limiters (impacts, permanent contact)
LIMITER_PRESETS = ("piston", "fig3_periodic", "fig3_quasiperiodic", "fig3_chaotic", "fig3_quasiperiodic_impacts",
                   "c1_stop")


def load_yaml(path_or_preset: str | Path) -> tuple[Any, str, Path]:
    """Read YAML from a file path or a preset name; return (document, source label, base folder)."""
    path = resolve(path_or_preset)
    source = str(path)
    if not path.is_file():
        raise ConfigError("(file)", f"no such config file or preset (presets: {', '.join(PRESETS + LIMITER_PRESETS)})",
                          source)
    try:
        doc = strict_yaml.load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(unknown position)"
        raise ConfigError(where, f"not valid YAML: {getattr(exc, 'problem', exc)}", source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("(file)", f"cannot be read: {exc}", source) from None
    return doc, source, path.parent


def load_config(path_or_preset: str | Path, overrides: dict[str, Any] | None = None) -> ChainConfig:
    """Load and validate a YAML config, limiters included.

    Parameters
    ----------
    path_or_preset : str or Path
        A YAML file, or a bundled preset's name (a1, b1, c1, piston, fig3_periodic, ...).
    overrides : dict, optional
        Dotted paths to values in the file's units (``{"forcing.frequency_hz": 0.6}``,
        ``{"limiters[0].restitution": 0.5}``).

    Returns
    -------
    ChainConfig
        The SI model, initial state, time grid and the limiters' contacts
        (``limiters``; ``contact_model`` for the Exudyn penalty contact).
    """
    doc, source, base = load_yaml(path_or_preset)
    if not overrides:
        return build_config(doc, source, base)
    doc = apply_overrides(doc, overrides, "--set")
    try:
        return build_config(doc, source, base)
    except ConfigError as exc:  # a field the overrides set: name --set, not the file
        hit = [k for k in overrides if _same_field(exc.field, k)]
        if hit:
            raise ConfigError(exc.field, exc.message, f"--set {hit[0]}={overrides[hit[0]]}") from None
        raise


def _same_field(field: str, path: str) -> bool:
    """Whether a reported field lies at or below (or above) an override's path."""
    try:
        a = [str(t) for t in _path_tokens(field)] if field and field[0] not in "(" else []
        b = [str(t) for t in _path_tokens(path)]
    except ValueError:
        return False
    n = min(len(a), len(b))
    return n > 0 and a[:n] == b[:n]


def _path_tokens(path: str) -> list[str | int]:
    """'limiters[0].restitution' or 'limiters.0.restitution' -> ['limiters', 0, 'restitution']."""
    out: list[str | int] = []
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if name:
            out.append(int(name) if name.isdigit() else name)
        while rest:
            idx, _, rest = rest.partition("]")
            if not idx.strip().isdigit():
                raise ValueError(f"bad index [{idx}]")
            out.append(int(idx))
            rest = rest[1:] if rest.startswith("[") else rest
    return out


def apply_overrides(doc: Any, overrides: dict[str, Any], source: str | None = None) -> dict[str, Any]:
    """Return a copy of a YAML document with dotted-path values replaced. A path may index
    lists: ``limiters[0].restitution``, ``limiters.0.restitution``, ``chain.lumped.B[2]``
    (ConfigError naming the path when the list is too short or the node is not a list)."""
    import copy

    out = copy.deepcopy(doc) if isinstance(doc, dict) else {}
    for path, value in overrides.items():
        try:
            keys = _path_tokens(path)
        except ValueError as exc:
            raise ConfigError(path, f"{exc}: use name[i] or name.i for list entries", source) from None
        node: Any = out
        for depth, k in enumerate(keys):
            last = depth == len(keys) - 1
            where = "".join(f"[{x}]" if isinstance(x, int) else (f".{x}" if i else x)
                            for i, x in enumerate(keys[:depth + 1]))
            if isinstance(k, int):
                if node is None or node == {}:
                    raise ConfigError(where, "the config has no such list (nothing to index)", source)
                if not isinstance(node, list):
                    raise ConfigError(where, "is not a list, so it cannot be indexed", source)
                if not -len(node) <= k < len(node):
                    raise ConfigError(where, f"index {k} is out of range ({len(node)} entries)", source)
            elif not isinstance(node, dict):
                raise ConfigError(where, "the parent is not a mapping", source)
            if last:
                if keys == ["forcing", "type"] and value == "none" and isinstance(node, dict):
                    node.clear()  # forcing off: the old forcing's fields do not apply
                node[k] = value
            else:
                if isinstance(k, str) and not isinstance(node.get(k), (dict, list)):
                    node[k] = {}
                node = node[k]
    return out


def parse_set(items: Sequence[str], option: str = "--set") -> dict[str, Any]:
    """``["path.to.field=value", ...]`` (values read as YAML) -> {dotted path: value};
    a malformed item is a ``ConfigError`` naming the option."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(option, f"'{item}' is not of the form path.to.field=value")
        k, v = item.split("=", 1)
        if not k.strip() or any(not part.strip() for part in k.split(".")):
            raise ConfigError(option, f"'{item}': the path before '=' is empty or has an empty part")
        try:
            out[k.strip()] = yaml.safe_load(v)
        except yaml.YAMLError as exc:
            raise ConfigError(option, f"'{item}': the value is not valid YAML ({getattr(exc, 'problem', exc)})") from None
    return out
