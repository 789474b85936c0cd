"""The shared choices: --labels is parsed into a LabelSource by the CLI, not checked by hand."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from inon.choices import LABEL_SOURCES, label_source
from inon.cli import app


def test_label_source_accepts_the_choices_and_names_them_otherwise() -> None:
    assert [label_source(value) for value in LABEL_SOURCES] == ["robot", "trials"]
    with pytest.raises(ValueError, match="must be one of robot, trials, not 'sim'"):
        label_source("sim")


@pytest.mark.parametrize("command", ["train-model", "ego-diagnosis"])
def test_a_bad_labels_value_is_a_usage_error(command: str, tmp_path) -> None:
    args = ["experiment", command, "--trials", str(tmp_path), "--labels", "sim"]
    if command == "train-model":
        args += ["--model", str(tmp_path / "model")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "must be one of robot, trials" in result.output
