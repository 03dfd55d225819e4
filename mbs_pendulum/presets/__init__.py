"""The bundled presets (``<name>.yaml``) and how a config argument names its file.

Kept free of the config package's imports (pydantic, the model): the first-run helper
(``mbs_pendulum.precompile``) reads a config's file before the command loads it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["preset_path", "resolve"]


def preset_path(name: str) -> Path:
    """Path of a bundled preset (``mbs_pendulum/presets/<name>.yaml``, e.g. 'c1')."""
    return Path(str(resources.files("mbs_pendulum.presets") / f"{name.lower()}.yaml"))


def resolve(path_or_preset: str | Path) -> Path:
    """The file a config argument names: a file of that name if there is one, else the
    bundled preset of that name if there is one, else the path as given."""
    path = Path(str(path_or_preset))
    if path.is_file():
        return path
    preset = preset_path(str(path_or_preset))
    return preset if preset.is_file() else path
