"""The service's access token: read at start from --token-file or $INON_SERVE_TOKEN (never
the command line), and refused there when an HTTP client could not send it."""

from __future__ import annotations

import os
from pathlib import Path

from inon.serve.errors import ServeError

TOKEN_ENV = "INON_SERVE_TOKEN"
MAX_TOKEN_FILE_BYTES = 4096


def read_token(token_file: Path | None) -> str | None:
    """The access token from --token-file (its one line; one trailing newline is dropped) or
    $INON_SERVE_TOKEN, else None. Never from the command line, where other users of the
    machine could read it. A token a client could not send in an Authorization header (a
    second line, a space, a character beyond printable ASCII) is refused here, at start, not
    by locking every client out."""
    if token_file is not None:
        try:
            with token_file.open("rb") as handle:
                data = handle.read(MAX_TOKEN_FILE_BYTES + 1)
        except OSError as error:
            raise ServeError(f"cannot read the token file: {error.strerror}", token_file) from error
        if len(data) > MAX_TOKEN_FILE_BYTES:
            raise ServeError(f"the token file is over {MAX_TOKEN_FILE_BYTES} bytes", token_file)
        text = data.decode("utf-8", "replace").removesuffix("\n").removesuffix("\r")
        if not text.strip():
            raise ServeError("the token file is empty", token_file)
        check_token(text, token_file)
        return text
    token = os.environ.get(TOKEN_ENV, "").strip()
    if token:
        check_token(token, f"${TOKEN_ENV}")
    return token or None


def check_token(token: str, where: str | Path) -> None:
    """Refuse a token that an HTTP client cannot send as `Authorization: Bearer TOKEN`."""
    if "\n" in token or "\r" in token:
        raise ServeError(
            "the token file holds more than one line; it must hold the token alone, on one "
            "line (printable ASCII, no spaces)",
            where,
        )
    bad = next((c for c in token if not "!" <= c <= "~"), None)
    if bad is not None:
        kind = "a space" if bad.isspace() else f"the character U+{ord(bad):04X}"
        raise ServeError(
            f"the token holds {kind}; a token is printable ASCII without spaces (an HTTP "
            "header could not carry it, and every client would be refused)",
            where,
        )
