"""The detector shipped inside the package (src/inon/detector, `make model`): its card
matches its weights, it loads from the package alone (and the paper's object table), and
`inon predict`, `inon serve` answer with it when no --model is given."""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from inon.client import InonClient
from inon.experiments.engine.spec import WIDE_ATTENTION_ROW
from inon.ingest.bagwriter import BagFrame, write_bag
from inon.modelfolder import load_model_folder, shipped_model_dir
from inon.modelmanifest import MANIFEST_NAME
from inon.models.ego import EgoConfig, build_ego_model
from inon.predict import Predictor, Scan, save_predictor
from inon.predict_cli import predict_command
from inon.serve.app import create_app
from inon.serve.samples import depth_millimetres
from inon.trials import Trial
from servecases import running, simulated

# A Robot Pair: marbles dropped into a cup.
GRASPED, TARGET = "063-f_marbles", "065-a_cups"
REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def trial() -> Trial:
    """A trial of the real simulator at the robot's 640x480."""
    return simulated(GRASPED, TARGET, full_res=True)


@pytest.fixture(scope="module")
def bag(trial: Trial, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The trial as a ROS 1 bag, the way a robot records it (first frame pre, last post)."""
    return write_bag(
        tmp_path_factory.mktemp("bag") / "trial.bag",
        [
            BagFrame(10**9, trial.pre_rgb, depth_millimetres(trial.pre_depth)),
            BagFrame(2 * 10**9, trial.post_rgb, depth_millimetres(trial.post_depth)),
        ],
    )


def test_the_shipped_card_matches_its_weights_and_says_how_it_was_trained() -> None:
    folder = shipped_model_dir()
    manifest = json.loads((folder / MANIFEST_NAME).read_text())
    files = {p.name for p in folder.iterdir()}
    assert files == {p["name"] for p in manifest["parts"]} | {MANIFEST_NAME}
    for part in manifest["parts"]:
        data = (folder / part["name"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == part["sha256"], part["name"]
        assert len(data) == part["size"]
    assert sum((folder / name).stat().st_size for name in files) < 4 * 1024 * 1024
    provenance = manifest["provenance"]
    assert provenance["command"].startswith("inon experiment train-model --trials ")
    assert len(provenance["trials_sha256"]) == 64 and provenance["git_commit"]
    assert manifest["row"] == WIDE_ATTENTION_ROW.label and manifest["detector"] == "attention"
    loaded = load_model_folder()  # verifies every part against the manifest
    assert loaded.shipped and loaded.prior is not None and loaded.embeddings is not None
    assert loaded.ego.config.attention_widths == WIDE_ATTENTION_ROW.attention_widths
    for relation in ("in", "on"):
        figures = loaded.training.relations[relation]
        assert figures.test_accuracy is not None and 0.5 < figures.test_accuracy <= 1.0
        assert figures.calibration is not None and relation in loaded.training.temperature
    # The package data of an install holds every file of it.
    globs = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    shipped = globs["package-data"]["inon"]
    assert all(any(fnmatch(f"detector/{name}", glob) for glob in shipped) for name in files)


def test_inon_predict_answers_a_bag_with_the_shipped_detector(
    bag: Path, ycb_root: Path, tmp_path: Path
) -> None:
    cli = typer.Typer()
    cli.command()(predict_command)
    common = ["--grasped", GRASPED, "--target", TARGET, "--root", str(ycb_root)]
    result = CliRunner().invoke(cli, ["--bag", str(bag), *common, "--min-confidence", "0.8"])
    assert result.exit_code == 0, result.output
    answer = json.loads(result.stdout)
    shipped = Predictor.load(root=ycb_root)
    assert answer["model"] == shipped.model_name and answer["model"].startswith("shipped-")
    for relation in ("in", "on"):
        p = answer[f"p_{relation}"]
        assert math.isfinite(p) and 0.0 < p < 1.0
        assert answer["decision"][relation] in ("yes", "no", "abstain")
    assert answer["calibrated"] is True and answer["scan_used"] is True
    # Without a scan, the shipped object-data prior answers.
    prior = json.loads(CliRunner().invoke(cli, common).stdout)
    assert prior["scan_used"] is False and prior["model"] == answer["model"]
    # A given --model still wins, and the answer says so.
    other = save_predictor(tmp_path / "other", {"on": build_ego_model(EgoConfig(), 1)})
    result = CliRunner().invoke(cli, ["--bag", str(bag), *common, "--model", str(other)])
    assert result.exit_code == 0, result.output
    mine = json.loads(result.stdout)
    assert mine["model"] == Predictor.load(other, root=ycb_root).model_name != answer["model"]
    assert mine["p_in"] is None


def test_inon_serve_answers_with_the_shipped_detector(trial: Trial, ycb_root: Path) -> None:
    predictor = Predictor.load(root=ycb_root)
    with running(create_app(predictor)) as url, InonClient(url) as client:
        card = client.model_card()
        assert card["shipped"] is True and card["row"] == WIDE_ATTENTION_ROW.label
        assert card["parts"] == {p.name: p.sha256 for p in load_model_folder().manifest.parts}
        assert card["trained_by"]["command"].startswith("inon experiment train-model")
        pre = Scan(trial.pre_rgb, trial.pre_depth)
        post = Scan(trial.post_rgb, trial.post_depth)
        answer = client.predict(pre, post, grasped=GRASPED, target=TARGET)
        expected = predictor.predict(pre, post, grasped=GRASPED, target=TARGET).to_json()
        assert answer == expected and answer["model"] == predictor.model_name
