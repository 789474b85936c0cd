"""One way to say the survey camera's pose: --survey NAME or an eye X,Y,Z, checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.objects.catalog import Catalog
from inon.sim.camera import SURVEY_POSES
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, SimDomain, TrialSimulator, parse_survey, survey_domains


def test_a_survey_is_a_named_pose_or_an_eye() -> None:
    assert parse_survey("overhead") == "overhead" and parse_survey(" side ") == "side"
    assert parse_survey("0.1,-0.3,0.45") == (0.1, -0.3, 0.45)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("sideways", "must be one of overhead, side or an eye"),
        ("0.1,-0.3", "must be one of overhead, side or an eye"),
        ("a,b,c", "must be one of overhead, side or an eye"),
        ("0.1,-0.3,nan", "three finite numbers"),
        ("0.1,-0.3,0.0", "must look down"),
        ("0,0.001,0.44", "straight above"),
        ("0.02,-0.02,0.08", "within 0.1 m"),
    ],
)
def test_a_bad_survey_is_refused_saying_why(text: str, problem: str) -> None:
    with pytest.raises(SimError, match=problem):
        parse_survey(text)


def test_survey_domains_keep_the_default_set_for_one_named_pose() -> None:
    assert survey_domains([]) == ("overhead", ())
    assert survey_domains(["side"]) == ("side", ())
    side = SURVEY_POSES["side"]
    survey, domains = survey_domains(["overhead", "side", (0.1, -0.3, 0.45)], [1.0, 2.0])
    assert survey == "overhead"
    assert domains == (
        SimDomain(None, 1.0),
        SimDomain(None, 2.0),
        SimDomain(side.eye, 1.0, look_at=side.look_at),
        SimDomain(side.eye, 2.0, look_at=side.look_at),
        SimDomain((0.1, -0.3, 0.45), 1.0),
        SimDomain((0.1, -0.3, 0.45), 2.0),
    )
    with pytest.raises(SimError, match="must look down"):
        SimDomain((0.0, -0.3, -0.1))


def test_a_named_pose_as_a_domain_is_that_pose(catalog: Catalog) -> None:
    """`--survey overhead --survey side`: the side domain's pixels are `--survey side`'s."""
    _, domains = survey_domains(["overhead", "side"])
    pair = ("077_rubiks_cube", "024_bowl")
    with TrialSimulator(SimConfig(trials=1, width=64, height=48, domains=domains), catalog) as sim:
        as_domain, _ = sim.simulate(*pair, 1)  # trial 1: the second domain, side
    with TrialSimulator(SimConfig(trials=2, width=64, height=48, survey="side"), catalog) as sim:
        alone, _ = sim.simulate(*pair, 1)
    for name in ("pre_rgb", "post_rgb", "pre_depth", "post_depth"):
        np.testing.assert_array_equal(getattr(as_domain, name), getattr(alone, name))
    assert as_domain.source.endswith("look=0,0,0.04;noise=1")


def test_cli_refuses_a_bad_survey_in_one_line(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["sim", "run", "--out", str(tmp_path / "ds"), "--survey", "0,0,0.5"]
    )
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == [
        "error: camera eye (0.0, 0.0, 0.5) is straight above the point it looks at; move it "
        "0.01 m or more sideways"
    ]
    assert not (tmp_path / "ds").exists()
