"""The shared choices: --labels is parsed into a LabelSource by the CLI, not checked by hand."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.choices import CROPS, LABEL_SOURCES, label_source, one_of
from inon.cli import app


def test_label_source_accepts_the_choices_and_names_them_otherwise() -> None:
    assert [label_source(value) for value in LABEL_SOURCES] == ["robot", "trials"]
    with pytest.raises(ValueError, match="must be one of robot, trials, not 'sim'"):
        label_source("sim")


@pytest.mark.parametrize("command", ["train-model", "ego-diagnosis"])
def test_a_bad_labels_value_is_a_usage_error(command: str, tmp_path: Path) -> None:
    args = ["experiment", command, "--trials", str(tmp_path), "--labels", "sim"]
    if command == "train-model":
        args += ["--model", str(tmp_path / "model")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "must be one of robot, trials" in result.output


def test_one_of_types_a_known_value_and_gives_none_for_another() -> None:
    assert one_of("turntable", CROPS) == "turntable"
    assert one_of("sideways", CROPS) is None


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["experiment", "robotpairs", "--table", "III"], "must be one of all, II, A2"),
        (["experiment", "allpairs", "--crop", "square"], "must be one of full, turntable, object"),
        (["experiment", "allpairs", "--executor", "spark"], "must be one of local, ray"),
        (["sim", "run", "--out", "x", "--executor", "spark"], "must be one of local, ray"),
        (["experiment", "train-model", "--on-reading", "both"], "must be one of labelled, paper"),
    ],
)
def test_a_bad_choice_is_a_usage_error_naming_the_choices(args: list[str], named: str) -> None:
    if args[1] == "train-model":
        args = [*args, "--trials", "t", "--model", "m"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert named in " ".join(result.output.replace("│", " ").split())  # the box wraps lines
