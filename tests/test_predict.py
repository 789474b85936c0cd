"""Inference: saved model folders, scans from files and real bags, the `inon predict` command."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
import typer
from PIL import Image
from typer.testing import CliRunner

from inon.data import load_objects
from inon.features.objects import ObjectEmbeddings
from inon.features.rgbd import rgbd_features
from inon.ingest.bagwriter import BagFrame, write_bag
from inon.ingest.scans import ScanError, read_bag_scans, read_scan
from inon.models.ego import EgoConfig, ModelError, build_ego_model
from inon.models.inputs import model_inputs
from inon.models.object_data import ObjectDataClassifier
from inon.models.object_prior import load_prior
from inon.predict import PredictError, Predictor, Scan, save_predictor
from inon.predict_cli import predict_command
from scancases import npy_header, png_header

GRASPED, TARGET = "063-f_marbles", "065-a_cups"


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _object_config(embeddings: ObjectEmbeddings) -> EgoConfig:
    return EgoConfig(
        object_data=True,
        vision_dim=embeddings.vision.shape[1],
        language_dim=embeddings.language.shape[1],
    )


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory, embeddings: ObjectEmbeddings) -> Path:
    config = _object_config(embeddings)
    models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
    folder = tmp_path_factory.mktemp("model") / "ego-pre"
    save_predictor(folder, models, embeddings=embeddings, metadata={"row": "test"})
    return folder


def _scans(seed: int, height: int = 480, width: int = 640) -> tuple[Scan, Scan]:
    rng = np.random.default_rng(seed)
    depth_mm = rng.integers(500, 900, size=(2, height, width)).astype(np.uint16)
    depth_mm[:, :, :20] = 0  # no sensor return at the left edge
    rgb = rng.integers(0, 256, size=(2, height, width, 3), dtype=np.uint8)
    scans = [Scan(rgb[i], np.where(depth_mm[i] > 0, depth_mm[i] / 1000, np.nan)) for i in (0, 1)]
    return scans[0], scans[1]


def _expected(model_dir: Path, pre: Scan, post: Scan, embeddings: ObjectEmbeddings) -> dict:
    """P(yes) computed by hand from the saved weights: features -> model -> softmax."""
    from inon.models.ego import load_ego_models

    saved = load_ego_models(model_dir)
    color, depth = rgbd_features(
        pre.rgb, post.rgb, pre.depth.astype(np.float32), post.depth.astype(np.float32)
    )
    vision, language = embeddings.pair_deltas([GRASPED], [TARGET])
    inputs = model_inputs(
        color=color[None], depth=depth[None], vision_delta=vision, language_delta=language
    )
    with torch.no_grad():
        return {
            relation: float(torch.softmax(model(**inputs), 1)[0, 1])
            for relation, model in saved.models.items()
        }


def test_prediction_matches_the_saved_model_run_by_hand(
    model_dir: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    predictor = Predictor.load(model_dir, root=ycb_root)
    pre, post = _scans(seed=1)
    prediction = predictor.predict(pre, post, grasped=GRASPED, target=TARGET)
    expected = _expected(model_dir, pre, post, embeddings)
    assert prediction.p_in == pytest.approx(expected["in"], abs=1e-6)
    assert prediction.p_on == pytest.approx(expected["on"], abs=1e-6)
    assert prediction.target_is_container
    many = predictor.predict_many([pre, post], [post, pre], [GRASPED] * 2, [TARGET] * 2)
    assert many[0] == prediction and many[1] != prediction


def test_names_resolve_through_the_object_table(model_dir: Path, ycb_root: Path) -> None:
    predictor = Predictor.load(model_dir, root=ycb_root)
    pre, post = _scans(seed=2, height=48, width=64)  # already pooled scans work too
    prediction = predictor.predict(pre, post, grasped=f"  {GRASPED} ", target="024_bowl")
    assert prediction.grasped == GRASPED
    bowl = load_objects(ycb_root).resolve("024_bowl")
    assert prediction.target == bowl.name
    assert prediction.target_is_container == bowl.is_container
    from inon.objects import UnknownObjectError

    with pytest.raises(UnknownObjectError, match="065-a_cups"):
        predictor.predict(pre, post, grasped=GRASPED, target="065-a_cup")


def test_files_and_bags_give_the_same_scans(tmp_path: Path) -> None:
    pre, post = _scans(seed=3)
    rgb_path, depth_png, depth_npy = tmp_path / "pre.png", tmp_path / "d.png", tmp_path / "d.npy"
    Image.fromarray(pre.rgb).save(rgb_path)
    depth_mm = np.nan_to_num(pre.depth * 1000).round().astype(np.uint16)
    Image.fromarray(depth_mm).save(depth_png)
    np.save(depth_npy, pre.depth.astype(np.float32))
    for depth_file in (depth_png, depth_npy):
        scan = read_scan([depth_file, rgb_path], which="pre")  # either order
        np.testing.assert_array_equal(scan.rgb, pre.rgb)
        np.testing.assert_allclose(scan.depth, pre.depth, rtol=1e-6, equal_nan=True)

    frames = [
        BagFrame(1_000_000_000 + i * 50_000_000, scan.rgb, depth)
        for i, (scan, depth) in enumerate(
            [
                (pre, depth_mm),
                (pre, depth_mm),
                (post, np.nan_to_num(post.depth * 1000).round().astype(np.uint16)),
            ]
        )
    ]
    bag = write_bag(tmp_path / "trial.bag", frames)
    bag_pre, bag_post = read_bag_scans(bag)
    np.testing.assert_array_equal(bag_pre.rgb, pre.rgb)
    np.testing.assert_allclose(bag_pre.depth, pre.depth, rtol=1e-6, equal_nan=True)
    np.testing.assert_array_equal(bag_post.rgb, post.rgb)
    assert read_scan([bag], which="post").rgb.tobytes() == post.rgb.tobytes()


@pytest.mark.parametrize(
    ("files", "message"),
    [
        (["a.png"], "give one bag, or an RGB image and a depth map"),
        (["a.png", "b.png"], "one 8-bit colour image and one depth map"),
        (["a.png", "absent.npy"], "no such file"),
    ],
)
def test_bad_scan_files_are_clear_errors(tmp_path: Path, files: list[str], message: str) -> None:
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "a.png")
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "b.png")
    with pytest.raises(ScanError, match=message):
        read_scan([tmp_path / f for f in files], which="pre")


def test_mismatched_sizes_and_unreadable_depth_are_refused(tmp_path: Path) -> None:
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "rgb.png")
    np.save(tmp_path / "small.npy", np.ones((40, 64), np.float32))
    with pytest.raises(ScanError, match="colour is 64x48 but depth is 64x40"):
        read_scan([tmp_path / "rgb.png", tmp_path / "small.npy"], which="post")
    np.save(tmp_path / "millimetres.npy", np.full((48, 64), 450.0, np.float32))
    with pytest.raises(ScanError, match="450 m.*millimetres read as metres") as error:
        read_scan([tmp_path / "rgb.png", tmp_path / "millimetres.npy"], which="post")
    assert error.value.path == tmp_path / "millimetres.npy"
    # integer depth is millimetres: metres saved as integers (1 m -> 1) are refused, not 1 mm
    np.save(tmp_path / "metres_as_int.npy", np.full((48, 64), 1, np.int32))
    with pytest.raises(ScanError, match="1.0 mm.*metres stored as integer millimetres"):
        read_scan([tmp_path / "rgb.png", tmp_path / "metres_as_int.npy"], which="post")
    (tmp_path / "broken.npy").write_bytes(b"not numpy")
    with pytest.raises(ScanError, match="not a PNG, JPEG or .npy file"):
        read_scan([tmp_path / "rgb.png", tmp_path / "broken.npy"], which="post")


def test_embeddings_from_other_encoders_are_refused(
    model_dir: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    other = ObjectEmbeddings(
        embeddings.names,
        embeddings.vision,
        embeddings.language,
        "resnet152/object",
        embeddings.language_encoder,
    )
    saved = re.escape(f"vision encoder '{embeddings.vision_encoder}'")
    with pytest.raises(ModelError, match=f"{saved}.*'resnet152/object'"):
        Predictor.load(model_dir, root=ycb_root, embeddings=other)
    same = Predictor.load(model_dir, root=ycb_root, embeddings=embeddings)
    assert same.embeddings is embeddings


def test_an_ego_only_folder_needs_no_embeddings(tmp_path: Path, ycb_root: Path) -> None:
    save_predictor(tmp_path / "ego", {"on": build_ego_model(EgoConfig(), 3)})
    predictor = Predictor.load(tmp_path / "ego", root=ycb_root)
    assert not (tmp_path / "ego" / "object_embeddings.safetensors").exists()
    prediction = predictor.predict(*_scans(seed=4), grasped=GRASPED, target=TARGET)
    assert prediction.p_in is None and 0.0 < (prediction.p_on or 0.0) < 1.0


@pytest.fixture()
def cli() -> typer.Typer:
    app = typer.Typer()
    app.command()(predict_command)
    return app


def test_cli_prints_json_for_files_and_for_one_bag(
    cli: typer.Typer,
    model_dir: Path,
    ycb_root: Path,
    tmp_path: Path,
    embeddings: ObjectEmbeddings,
) -> None:
    pre, post = _scans(seed=5)
    paths = {}
    for name, scan in (("pre", pre), ("post", post)):
        Image.fromarray(scan.rgb).save(tmp_path / f"{name}.png")
        np.save(tmp_path / f"{name}.npy", scan.depth.astype(np.float32))
        paths[name] = [
            "--" + name,
            str(tmp_path / f"{name}.png"),
            "--" + name,
            str(tmp_path / f"{name}.npy"),
        ]
    common = [
        "--model",
        str(model_dir),
        "--grasped",
        GRASPED,
        "--target",
        TARGET,
        "--root",
        str(ycb_root),
    ]
    result = CliRunner().invoke(cli, [*common, *paths["pre"], *paths["post"]])
    assert result.exit_code == 0, result.output
    printed = json.loads(result.stdout)
    expected = _expected(model_dir, pre, post, embeddings)
    assert printed["p_in"] == pytest.approx(expected["in"], abs=1e-6)
    assert printed["p_on"] == pytest.approx(expected["on"], abs=1e-6)
    assert printed["grasped"] == GRASPED and printed["target_is_container"] is True

    to_mm = lambda scan: np.nan_to_num(scan.depth * 1000).round().astype(np.uint16)  # noqa: E731
    bag = write_bag(
        tmp_path / "trial.bag",
        [BagFrame(10**9, pre.rgb, to_mm(pre)), BagFrame(2 * 10**9, post.rgb, to_mm(post))],
    )
    result = CliRunner().invoke(cli, [*common, "--bag", str(bag)])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["p_on"] == pytest.approx(printed["p_on"], abs=1e-4)

    arguments = [*common, *paths["pre"], *paths["post"], "--min-confidence", "0.99"]
    result = CliRunner().invoke(cli, arguments)
    assert result.exit_code == 0, result.output
    answer = json.loads(result.stdout)
    for relation in ("in", "on"):
        p = answer[f"p_{relation}"]
        assert answer["decision"][relation] == (
            "abstain" if max(p, 1 - p) < 0.99 else ("yes" if p >= 0.5 else "no")
        )
    assert set(answer["expected_at_this_setting"]) <= {"in", "on"}


def test_cli_errors_are_one_line_and_exit_non_zero(
    cli: typer.Typer, model_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    common = ["--grasped", GRASPED, "--target", TARGET, "--root", str(ycb_root)]
    cases = [
        (["--model", str(model_dir), *common], "no object-data prior"),
        (["--model", str(model_dir), *common, "--pre", "x.bag"], "give both --pre and --post"),
        (["--model", str(tmp_path), *common, "--bag", str(tmp_path / "x.bag")], "not a saved"),
        (["--model", str(model_dir), *common, "--bag", "x.bag", "--pre", "y.bag"], "not both"),
    ]
    for arguments, message in cases:
        result = CliRunner().invoke(cli, arguments)
        assert result.exit_code == 1
        assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_cli_refuses_wrong_and_oversized_scan_files_in_one_line(
    cli: typer.Typer, model_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    colour, depth, grey = tmp_path / "colour.png", tmp_path / "depth.png", tmp_path / "grey.png"
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(colour)
    Image.fromarray(np.full((48, 64), 700, np.uint16)).save(depth)
    Image.fromarray(np.full((48, 64), 120, np.uint8)).save(grey)
    (tmp_path / "huge.npy").write_bytes(npy_header((100_000, 100_000)))
    (tmp_path / "huge.png").write_bytes(png_header(20_000, 20_000))
    (tmp_path / "large.png").write_bytes(png_header(10_000, 10_000))  # Pillow warns at this size
    cases = [
        ([colour, grey], "one 8-bit colour image and one depth map"),
        ([colour, tmp_path / "huge.npy"], "array is 100000x100000, larger than any scan"),
        ([tmp_path / "huge.png", depth], "image is 20000x20000, larger than any scan"),
        ([tmp_path / "large.png", depth], "image is 10000x10000, larger than any scan"),
    ]
    common = ["--model", str(model_dir), "--grasped", GRASPED, "--target", TARGET]
    post = ["--post", str(colour), "--post", str(depth)]
    for files, message in cases:
        pre = [argument for path in files for argument in ("--pre", str(path))]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = CliRunner().invoke(cli, [*common, "--root", str(ycb_root), *pre, *post])
        assert result.exit_code == 1, result.output
        assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
        assert not [w for w in caught if issubclass(w.category, Image.DecompressionBombWarning)]


def _prior_models(embeddings: ObjectEmbeddings) -> dict[str, ObjectDataClassifier]:
    dims = embeddings.vision.shape[1], embeddings.language.shape[1]
    models = {}
    for seed, relation in enumerate(("in", "on"), start=7):
        torch.manual_seed(seed)
        models[relation] = ObjectDataClassifier(*dims).eval()
    return models


@pytest.fixture(scope="module")
def prior_dir(tmp_path_factory: pytest.TempPathFactory, embeddings: ObjectEmbeddings) -> Path:
    """An Ego-only model folder with an object-data prior beside it (as train-model saves)."""
    folder = tmp_path_factory.mktemp("prior") / "ego-with-prior"
    save_predictor(
        folder,
        {"in": build_ego_model(EgoConfig(), 1), "on": build_ego_model(EgoConfig(), 2)},
        embeddings=embeddings,
        prior=_prior_models(embeddings),
        prior_metadata={"row": "L+V", "temperature": {"in": 2.0, "on": 0.5}},
    )
    return folder


def test_the_prior_answers_from_object_data_alone(
    prior_dir: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    predictor = Predictor.load(prior_dir, root=ycb_root)
    prediction = predictor.predict_prior(grasped=GRASPED, target=TARGET)
    assert not prediction.scan_used and prediction.to_json()["scan_used"] is False
    vision, language = embeddings.pair_deltas([GRASPED], [TARGET])
    inputs = model_inputs(vision_delta=vision, language_delta=language)
    saved = load_prior(prior_dir)
    assert saved is not None and saved.encoders == embeddings.encoders
    for relation, temperature in (("in", 2.0), ("on", 0.5)):
        with torch.no_grad():
            logits = _prior_models(embeddings)[relation](**inputs) / temperature
        expected = float(torch.softmax(logits, 1)[0, 1])
        assert getattr(prediction, f"p_{relation}") == pytest.approx(expected, abs=1e-6)
    # the scans' models are untouched by the prior: an Ego model still reads scans only
    with_scans = predictor.predict(*_scans(seed=6), grasped=GRASPED, target=TARGET)
    assert with_scans.scan_used and with_scans.p_on != prediction.p_on
    many = predictor.predict_prior_many([GRASPED, "024_bowl"], [TARGET, TARGET])
    assert many[0] == prediction and many[1].p_in != prediction.p_in


def test_saving_again_without_a_prior_removes_the_old_one(
    tmp_path: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    folder = tmp_path / "model"
    models = {"on": build_ego_model(EgoConfig(), 3)}
    save_predictor(folder, models, embeddings=embeddings, prior=_prior_models(embeddings))
    assert load_prior(folder) is not None
    save_predictor(folder, models)
    assert load_prior(folder) is None
    with pytest.raises(PredictError, match="no object-data prior"):
        Predictor.load(folder, root=ycb_root).predict_prior(grasped=GRASPED, target=TARGET)


def test_cli_without_scans_answers_from_the_prior(
    cli: typer.Typer, prior_dir: Path, ycb_root: Path
) -> None:
    arguments = ["--model", str(prior_dir), "--grasped", GRASPED, "--target", TARGET]
    result = CliRunner().invoke(cli, [*arguments, "--root", str(ycb_root)])
    assert result.exit_code == 0, result.output
    answer = json.loads(result.stdout)
    assert answer["scan_used"] is False and "prior" in answer["answered_by"]
    expected = Predictor.load(prior_dir, root=ycb_root).predict_prior(
        grasped=GRASPED, target=TARGET
    )
    assert answer["p_in"] == pytest.approx(expected.p_in) and answer["calibrated"] is True
    result = CliRunner().invoke(cli, [*arguments, "--min-confidence", "0.5"])
    assert result.exit_code == 0, result.output
    assert set(json.loads(result.stdout)["decision"]) == {"in", "on"}


def test_a_folder_that_is_not_a_bag_says_so(
    cli: typer.Typer, model_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "bagx"
    folder.mkdir()
    arguments = ["--model", str(model_dir), "--grasped", GRASPED, "--target", TARGET]
    result = CliRunner().invoke(cli, [*arguments, "--root", str(ycb_root), "--bag", str(folder)])
    assert result.exit_code == 1
    assert "not a ROS 2 bag (a bag folder holds metadata.yaml)" in result.stderr
    assert "Expected metadata file" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_name_that_is_not_exact_is_said_and_recorded_as_in_ingest(
    cli: typer.Typer, model_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    pre, post = _scans(seed=6)
    arguments = ["--model", str(model_dir), "--root", str(ycb_root), "--target", TARGET]
    for name, scan in (("pre", pre), ("post", post)):
        Image.fromarray(scan.rgb).save(tmp_path / f"{name}.png")
        np.save(tmp_path / f"{name}.npy", scan.depth.astype(np.float32))
        arguments += [f"--{name}", str(tmp_path / f"{name}.png")]
        arguments += [f"--{name}", str(tmp_path / f"{name}.npy")]
    result = CliRunner().invoke(cli, [*arguments, "--grasped", "063-F_Marbles"])
    assert result.exit_code == 0, result.output
    answer = json.loads(result.stdout)
    assert answer["grasped"] == GRASPED and answer["typed"] == {"grasped": "063-F_Marbles"}
    assert f"note: grasped '063-F_Marbles' read as '{GRASPED}'" in result.stderr
    exact = CliRunner().invoke(cli, [*arguments, "--grasped", GRASPED])
    assert "typed" not in json.loads(exact.stdout) and "note:" not in exact.stderr
    unknown = CliRunner().invoke(cli, [*arguments, "--grasped", "zebra"])
    assert unknown.exit_code == 1 and "object name 'zebra' matches no object" in unknown.stderr
