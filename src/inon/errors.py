"""The one base exception of inon; each package derives its own from it.

The CLI turns any InonError into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path

MAX_REASON_CHARS = 400
# Every error a user sees (a CLI line, an HTTP body, a ROS message) is at most this long...
MAX_MESSAGE_CHARS = 2000
MAX_MESSAGE_LINES = 3  # ...and this many lines
MAX_ECHO_CHARS = 80  # what an error repeats of a value the user gave (a name, a field)
MAX_NAME_CHARS = 256  # an object name longer than this is refused before any fuzzy matching


def short_reason(error: object, limit: int = MAX_REASON_CHARS) -> str:
    """An error's text cut to its first line and `limit` characters (libraries sometimes put
    a whole file header into their message)."""
    text = str(error).strip()
    lines = text.splitlines() or [""]
    first = lines[0]
    if len(first) > limit:
        return f"{first[:limit]}... ({len(text) - limit} more characters)"
    return first + (f" ... ({len(lines) - 1} more lines)" if len(lines) > 1 else "")


def echo(value: object, limit: int = MAX_ECHO_CHARS) -> str:
    """A value the user gave, as an error repeats it: its repr, cut to `limit` characters of
    the value with the length of the rest (a 15 MB name is never sent back whole)."""
    text = value if isinstance(value, str) else str(value)
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text) - limit} more characters)"


def bounded_message(
    text: str, max_chars: int = MAX_MESSAGE_CHARS, max_lines: int = MAX_MESSAGE_LINES
) -> str:
    """`text` within `max_lines` lines and `max_chars` characters, saying what was cut: the
    one bound every error message keeps, whichever path prints it."""
    lines = text.splitlines() or [""]
    cut_lines = len(lines) - max_lines
    if cut_lines > 0:
        lines = [*lines[: max_lines - 1], f"{lines[max_lines - 1]} ... ({cut_lines} more lines)"]
    shown = "\n".join(lines)
    if len(shown) > max_chars:
        note = f"... ({len(shown) - max_chars + 40} more characters)"
        shown = shown[: max_chars - 40] + note
    return shown


class InonError(Exception):
    """An error a user can act on: it names the file (when there is one) and the reason.
    Its message is bounded (`bounded_message`), so no input echoed in it floods a terminal,
    a response or a log."""

    def __init__(self, reason: str, path: str | Path | None = None) -> None:
        self.reason = bounded_message(str(reason))
        self.path = None if path is None else Path(path)
        where = "" if self.path is None else f"{short_reason(self.path, MAX_REASON_CHARS)}: "
        super().__init__(bounded_message(where + self.reason))
