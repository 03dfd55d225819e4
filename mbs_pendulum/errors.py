"""The project's own error types: each names the field, file or line at fault."""

from __future__ import annotations


def one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped, so that a message stays one line.

    A value quoted into a message (a YAML key, a CSV cell) may itself hold a newline;
    it is shown escaped (``\\n``) rather than breaking the CLI's one-line report.
    """
    return "".join(ch if ch.isprintable() or ch == " " else repr(ch)[1:-1] for ch in text)


class MbsPendulumError(Exception):
    """Base class: the CLI prints these as one line, never as a traceback."""

    def __init__(self, message: str = "", *args: object) -> None:
        super().__init__(one_line(str(message)), *args)


class ConfigError(MbsPendulumError, ValueError):
    """A configuration that cannot be used. ``field`` is the dotted path (e.g. ``chain.lumped.B``)."""

    def __init__(self, field: str, message: str, source: str | None = None) -> None:
        self.field = field
        self.message = message
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


class DataError(MbsPendulumError, ValueError):
    """Malformed measured data; names the file and, where it applies, line and column."""

    def __init__(self, file: str, message: str, line: int | None = None, column: str | None = None) -> None:
        self.file = file
        self.line = line
        self.column = column
        self.message = message
        loc = file
        if line is not None:
            loc += f", line {line}"
        if column is not None:
            loc += f", column '{column}'"
        super().__init__(f"{loc}: {message}")


class SimulationError(MbsPendulumError, RuntimeError):
    """A run that failed (diverged, step underflow); ``partial`` holds what was computed."""

    def __init__(self, message: str, partial: object | None = None) -> None:
        self.partial = partial
        super().__init__(message)
