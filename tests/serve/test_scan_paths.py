"""One scan, one answer: the same colour image and 16-bit depth map in millimetres, fed through
every way into inon (the `inon predict` command with PNG files, .npy arrays and a bag, the
Python API, `/v1/predict` on a real server on 127.0.0.1, the ROS node's decoding of
sensor_msgs/Image frames, and a trial ingested from a real bag by `inon ingest bags`), gives
p_in and p_on with a difference of exactly 0. The model is an M_att (the row `inon predict`
serves by default), whose "O_G changed this cell" masks threshold the depth change at 1 cm: a
change of exactly 10 mm lands on either side of it if one path rounds millimetres to metres
differently from another."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.client import InonClient
from inon.ingest.bagwriter import BagFrame, write_bag
from inon.ingest.scans import read_scan
from inon.models.ego import EgoConfig, build_ego_model
from inon.predict import Predictor, Scan, save_predictor
from inon.serve.app import create_app
from inon.serve.ros import DropAnswerer
from inon.serve.samples import png_bytes
from inon.trials import TrialDataset
from servecases import GRASPED, TARGET, cli_predict, image_message, running


def _scan_mm(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """64x48 colour and depth in millimetres (0: no return), as a camera driver gives them:
    seed 1 a pre scan of one target standing 4 to 10 cm out of the table, seed 2 its post
    scan, where most of the target's top came exactly 10 mm nearer."""
    rng = np.random.default_rng(0)
    depth_mm = (800 + rng.integers(0, 3, size=(48, 64))).astype(np.uint16)
    depth_mm[15:35, 20:44] = rng.integers(700, 760, size=(20, 24))
    if seed == 2:
        depth_mm[18:32, 23:41] -= 10
    depth_mm[rng.random(depth_mm.shape) < 0.03] = 0
    rgb = np.random.default_rng(seed).integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
    return rgb, depth_mm


def _answer(source: str, values: dict[str, Any]) -> tuple[str, float, float]:
    return source, float(values["p_in"]), float(values["p_on"])


@pytest.fixture(scope="module")
def attention_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    config = EgoConfig(detector="attention")
    models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
    return save_predictor(tmp_path_factory.mktemp("attention") / "model", models)


@pytest.fixture(scope="module")
def scan_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Path]]:
    """Per scan (pre, post): the colour and depth as PNGs and as .npy arrays."""
    folder = tmp_path_factory.mktemp("scan-files")
    files: dict[str, dict[str, Path]] = {}
    for which, seed in (("pre", 1), ("post", 2)):
        rgb, depth_mm = _scan_mm(seed)
        files[which] = {
            "color_png": folder / f"{which}_color.png",
            "depth_png": folder / f"{which}_depth.png",
            "color_npy": folder / f"{which}_color.npy",
            "depth_npy": folder / f"{which}_depth.npy",
        }
        files[which]["color_png"].write_bytes(png_bytes(rgb))
        files[which]["depth_png"].write_bytes(png_bytes(depth_mm))
        np.save(files[which]["color_npy"], rgb)
        np.save(files[which]["depth_npy"], depth_mm)
    return files


def test_every_path_gives_the_same_answer_for_one_scan(
    scan_files: dict[str, dict[str, Path]], attention_model: Path, ycb_root: Path, tmp_path: Path
) -> None:
    predictor = Predictor.load(attention_model, root=ycb_root)
    model = ["--model", str(attention_model), "--root", str(ycb_root)]
    objects = ["--grasped", GRASPED, "--target", TARGET]
    pre, post = scan_files["pre"], scan_files["post"]
    answers = []

    # The Python API: files read by the one decoder, then the Predictor.
    scans = {w: read_scan([f["color_png"], f["depth_png"]], which=w) for w, f in scan_files.items()}
    reference = predictor.predict(scans["pre"], scans["post"], grasped=GRASPED, target=TARGET)
    answers.append(_answer("python", reference.to_json()))

    # `inon predict` with PNGs (depth first: the files' content tells them apart) and .npy.
    for color, depth in (("color_png", "depth_png"), ("color_npy", "depth_npy")):
        arguments = ["--pre", str(pre[depth]), "--pre", str(pre[color])]
        arguments += ["--post", str(post[color]), "--post", str(post[depth])]
        answers.append(_answer(f"cli {color}", cli_predict(model + objects + arguments)))

    # `/v1/predict` uploads of the same files, through the Python client.
    with running(create_app(predictor)) as url, InonClient(url) as client:
        for color, depth in (("color_png", "depth_png"), ("color_npy", "depth_npy")):
            answer = client.predict(
                (pre[color], pre[depth]), (post[color], post[depth]), grasped=GRASPED, target=TARGET
            )
            answers.append(_answer(f"http {color}", answer))

    # The ROS node: rgb8 and 16UC1 frames, a pre and a post trigger.
    node = DropAnswerer(predictor, grasped=GRASPED, target=TARGET, frame_wait_s=0.0)
    ros = None
    for stamp, seed, which in ((1, 1, "pre"), (2, 2, "post")):
        rgb, depth_mm = _scan_mm(seed)
        node.on_color(image_message(rgb, stamp, "rgb8"))
        node.on_depth(image_message(depth_mm, stamp, "16UC1"))
        ros = node.on_trigger(which, arrived=stamp + 0.5)
    assert ros is not None and "error" not in ros, ros
    answers.append(_answer("ros", ros))

    # A real bag of the two frames: `inon predict --bag`, and `inon ingest bags` into a trial set.
    frames = [BagFrame(s * 10**9, *_scan_mm(seed)) for s, seed in ((1, 1), (2, 2))]
    bag = write_bag(tmp_path / "bags" / f"{GRASPED}#{TARGET}#1.bag", frames)
    answers.append(_answer("cli --bag", cli_predict(model + objects + ["--bag", str(bag)])))
    out = tmp_path / "trials"
    result = CliRunner().invoke(
        inon_cli,
        ["ingest", "bags", str(bag.parent), "--out", str(out), "--data-root", str(ycb_root)],
    )
    assert result.exit_code == 0, result.output
    dataset = TrialDataset.open(out)
    (trial,) = (dataset[key] for key in dataset)
    assert (trial.grasped, trial.target) == (GRASPED, TARGET)
    ingested = predictor.predict(
        Scan(trial.pre_rgb, trial.pre_depth),
        Scan(trial.post_rgb, trial.post_depth),
        grasped=GRASPED,
        target=TARGET,
    )
    answers.append(_answer("ingested trial", ingested.to_json()))

    _, p_in_alone, p_on_alone = answers[0]
    differences = {
        source: (abs(p_in - p_in_alone), abs(p_on - p_on_alone)) for source, p_in, p_on in answers
    }
    assert all(d == (0.0, 0.0) for d in differences.values()), differences
