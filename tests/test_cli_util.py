"""The CLI's error path: every error is at most 3 lines and 2 KB, whatever it echoes."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from inon._cli_util import reports_errors
from inon.cli import app
from inon.errors import MAX_MESSAGE_CHARS, MAX_MESSAGE_LINES, InonError

HUGE = "q" * 200_000


def _bounded(stderr: str) -> None:
    assert len(stderr.encode("utf-8")) <= 2048, stderr[:300]
    assert 1 <= len(stderr.strip().splitlines()) <= 3, stderr[:300]


@pytest.mark.parametrize(
    "reason",
    [HUGE, "line\n" * 5000, "[bold]not markup[/] " + HUGE, "\n".join([HUGE] * 4)],
)
def test_reports_errors_prints_a_bounded_error(reason: str) -> None:
    tiny = typer.Typer()

    @tiny.command()
    @reports_errors
    def fail() -> None:
        raise InonError(reason, path="/some/" + HUGE[:5000])

    result = CliRunner().invoke(tiny, [])
    assert result.exit_code == 1
    _bounded(result.stderr)
    assert result.stderr.startswith("error: ")
    if reason.startswith("[bold]"):
        assert "[bold]not markup[/]" in result.stderr  # printed as text


def test_an_error_is_bounded_wherever_it_is_printed() -> None:
    text = str(InonError("\n".join([HUGE] * 10)))
    assert len(text) <= MAX_MESSAGE_CHARS and len(text.splitlines()) <= MAX_MESSAGE_LINES


def test_commands_that_echo_a_huge_input_stay_within_the_bound(
    tmp_path: Path, ycb_root: Path
) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text(f"{HUGE},065-a_cups\n")  # past the csv module's field limit
    named = tmp_path / "named.csv"
    named.write_text(f"{HUGE[:100_000]},065-a_cups\n")
    photo = tmp_path / "p.png"
    photo.write_bytes(b"not a picture " * 10_000)
    commands = [
        ["sim", "run", "--pairs", str(pairs), "--out", str(tmp_path / "sim")],
        ["sim", "run", "--pairs", str(named), "--out", str(tmp_path / "sim")],
        ["objects", "add", HUGE, "--photo", str(photo), "--describe", "x", "--no-embed"]
        + ["--registry", str(tmp_path / "r"), "--root", str(ycb_root)],
        ["objects", "show", HUGE, "--registry", str(tmp_path / "r")],
        ["trials", "info", str(tmp_path / HUGE[:200])],
    ]
    for arguments in commands:
        result = CliRunner().invoke(app, arguments)
        assert result.exit_code == 1, (arguments[:2], result.output[:300])
        _bounded(result.stderr)
