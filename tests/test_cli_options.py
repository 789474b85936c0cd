"""inon.cli_options.option_group: a dataclass of options stands for its fields in a command."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import pytest
import typer
from typer.testing import CliRunner

from inon.cli_options import option_group

Size = Annotated[int, typer.Option("--size", min=1, help="How many.")]
Name = Annotated[str, typer.Option("--name", help="Called.")]


@dataclass(frozen=True)
class Group:
    size: Size = 3
    name: Name = "plain"


def _app() -> tuple[typer.Typer, list[object]]:
    app, seen = typer.Typer(), list[object]()

    @app.command()
    @option_group("group", Group)
    def command(
        first: Annotated[bool, typer.Option("--first")] = False,
        group: Group = Group(),
        last: Annotated[str, typer.Option("--last")] = "z",
    ) -> None:
        seen.append((first, group, last))

    return app, seen


def test_the_group_s_fields_are_options_in_its_place_and_the_command_gets_the_group() -> None:
    app, seen = _app()
    result = CliRunner().invoke(app, ["--size", "5", "--last", "y"])
    assert result.exit_code == 0, result.output
    assert seen == [(False, Group(5, "plain"), "y")]
    listed = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "200"}).output
    places = [listed.index(flag) for flag in ("--first", "--size", "--name", "--last")]
    assert places == sorted(places)


def test_a_group_field_s_own_checks_hold() -> None:
    app, seen = _app()
    result = CliRunner().invoke(app, ["--size", "0"])
    assert result.exit_code == 2 and not seen


def test_a_field_without_default_or_a_missing_parameter_is_refused() -> None:
    @dataclass(frozen=True)
    class NoDefault:
        size: Size

    with pytest.raises(TypeError, match="needs a default"):
        option_group("group", NoDefault)

    def command(other: int = 1) -> None: ...

    with pytest.raises(TypeError, match="no parameter 'group'"):
        option_group("group", Group)(command)
