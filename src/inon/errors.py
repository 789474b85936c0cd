"""The one base exception of inon; each package derives its own from it.

The CLI turns any InonError into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path

MAX_REASON_CHARS = 400


def short_reason(error: object, limit: int = MAX_REASON_CHARS) -> str:
    """An error's text cut to its first line and `limit` characters (libraries sometimes put
    a whole file header into their message)."""
    text = str(error).strip()
    lines = text.splitlines() or [""]
    first = lines[0]
    if len(first) > limit:
        return f"{first[:limit]}... ({len(text) - limit} more characters)"
    return first + (f" ... ({len(lines) - 1} more lines)" if len(lines) > 1 else "")


class InonError(Exception):
    """An error a user can act on: it names the file (when there is one) and the reason."""

    def __init__(self, reason: str, path: str | Path | None = None) -> None:
        self.reason = reason
        self.path = None if path is None else Path(path)
        super().__init__(f"{self.path}: {reason}" if self.path is not None else reason)
