"""`inon serve` listens beyond loopback only with an access token of at least 16 characters:
refused in one line before anything is loaded or bound otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.serve.access_token import TOKEN_ENV, read_token
from inon.serve.security import is_loopback


@pytest.mark.parametrize("host", ["127.0.0.1", "127.8.9.1", "::1", "[::1]", "localhost"])
def test_loopback_hosts(host: str) -> None:
    assert is_loopback(host)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.7", "robot.example"])
def test_hosts_beyond_this_machine(host: str) -> None:
    assert not is_loopback(host)


def test_binding_beyond_loopback_needs_a_long_enough_token(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    missing_model = tmp_path / "no-model-here"  # never reached: the binding is checked first
    serve = ["serve", "--model", str(missing_model), "--port", "0"]

    refused = CliRunner().invoke(inon_cli, [*serve, "--host", "0.0.0.0"])
    assert refused.exit_code == 1
    lines = refused.output.strip().splitlines()
    assert len(lines) == 1 and "needs an access token" in lines[0] and "0.0.0.0" in lines[0]

    short = tmp_path / "token"
    short.write_text("too-short\n", encoding="utf-8")
    refused = CliRunner().invoke(
        inon_cli, [*serve, "--host", "0.0.0.0", "--token-file", str(short)]
    )
    assert refused.exit_code == 1 and "at least 16 characters" in refused.output

    # With a good token the binding is allowed; the missing model is what stops it then.
    monkeypatch.setenv(TOKEN_ENV, "a-token-of-at-least-16-characters")
    stopped = CliRunner().invoke(inon_cli, [*serve, "--host", "0.0.0.0"])
    assert stopped.exit_code == 1 and "no model folder" in stopped.output


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("a-token-of-at-least-16-characters\nsecond-line\n", "more than one line"),
        ("a-token-of-at-least-16-characters-\u00e9\n", "U+00E9"),
        ("a token of at least 16 characters\n", "a space"),
    ],
)
def test_a_token_no_client_could_send_is_refused_at_start(
    tmp_path: Path, content: str, message: str
) -> None:
    token = tmp_path / "token"
    token.write_text(content, encoding="utf-8")
    serve = ["serve", "--model", str(tmp_path / "no-model"), "--port", "0"]
    refused = CliRunner().invoke(
        inon_cli, [*serve, "--host", "0.0.0.0", "--token-file", str(token)]
    )
    assert refused.exit_code == 1 and message in refused.output
    assert len(refused.output.strip().splitlines()) == 1 and "no model folder" not in refused.output


def test_one_trailing_newline_is_not_part_of_the_token(tmp_path: Path) -> None:
    token = tmp_path / "token"
    token.write_text("a-token-of-at-least-16-characters\r\n", encoding="ascii")
    assert read_token(token) == "a-token-of-at-least-16-characters"
