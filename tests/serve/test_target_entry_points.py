"""The target location through every entry point, on a real two-object scene (`targetcases`):
the Python API, `inon predict`, /v1/predict on a real 127.0.0.1 server (one at a time and
batched) and the ROS node's triggers. Without the location M_att abstains (several candidate
targets); with it, it answers for the box it says it looked at."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.client import InonClient, encode_scan, multipart_body
from inon.features.relief import SEVERAL_CANDIDATES, located_relief
from inon.ingest.scans import read_scan
from inon.predict import Predictor, Scan
from inon.serve.app import create_app
from inon.serve.batching import Batcher
from inon.serve.ros import DropAnswerer, parse_trigger
from inon.trials.location import TargetLocation, location_fields
from servecases import cli_predict, image_message, running, write_scan_files
from targetcases import GRASPED, TARGET, TwoObjects, fresh_attention_model, two_objects

INTRINSICS = (61.5, 61.5, 31.5, 23.5)  # a 64x48 image's, to project a point into it
DEPTH_M = 0.6


@pytest.fixture(scope="module")
def scene() -> TwoObjects:
    return two_objects(full_res=False)


@pytest.fixture(scope="module")
def attention_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return fresh_attention_model(tmp_path_factory.mktemp("attention") / "model")


@pytest.fixture(scope="module")
def attention(attention_model: Path, ycb_root: Path) -> Predictor:
    return Predictor.load(attention_model, root=ycb_root)


@pytest.fixture(scope="module")
def attention_service(attention: Predictor, attention_model: Path) -> Iterator[str]:
    with running(create_app(attention, model_dir=attention_model)) as url:
        yield url


def _point(pixel: tuple[float, float]) -> TargetLocation:
    """The 3D point DEPTH_M away that projects onto `pixel`."""
    fx, fy, cx, cy = INTRINSICS
    u, v = pixel
    point = ((u - cx) * DEPTH_M / fx, (v - cy) * DEPTH_M / fy, DEPTH_M)
    return TargetLocation(point_m=point, intrinsics=INTRINSICS)


def _pixel(u: float, v: float) -> TargetLocation:
    return TargetLocation(pixel=(u, v), image_size=(64, 48))


def test_the_python_api_abstains_without_the_location_and_looks_there_with_it(
    attention: Predictor, scene: TwoObjects
) -> None:
    pre, post = scene.scans()
    found = attention.predict(pre, post, grasped=GRASPED, target=TARGET)
    assert found.abstained == SEVERAL_CANDIDATES and (found.p_in, found.p_on) == (None, None)
    assert found.looked_at is not None and found.looked_at.source == "several candidates"
    assert len(found.looked_at.candidates) == 2 and found.decision("on", 0.5) == "abstain"

    alone = scene.alone
    _, bowl = located_relief(alone.pre_rgb, alone.post_rgb, alone.pre_depth, alone.post_depth)
    for location in (_pixel(*scene.target_pixel), _point(scene.target_pixel)):
        given = attention.predict(
            pre, post, grasped=GRASPED, target=TARGET, target_location=location
        )
        assert given.abstained is None and given.p_in is not None and given.p_on is not None
        assert given.looked_at is not None and given.looked_at.source == "given"
        assert given.looked_at.box == bowl.box and given.looked_at.footprint == bowl.footprint
        assert given.target_location == location
    on_box = attention.predict(
        pre,
        post,
        grasped=GRASPED,
        target=TARGET,
        target_location=_pixel(*scene.other_pixel),
    )
    assert on_box.looked_at is not None and on_box.looked_at.box != bowl.box


def test_the_paper_model_reads_the_whole_image_and_checks_the_location(
    predictor: Predictor, scene: TwoObjects
) -> None:
    pre, post = scene.scans()
    location = _pixel(*scene.target_pixel)
    answer = predictor.predict(pre, post, grasped=GRASPED, target=TARGET, target_location=location)
    assert answer.abstained is None and answer.p_on is not None
    assert answer.looked_at is not None
    assert (answer.looked_at.source, answer.looked_at.box) == ("whole image", (0, 0, 64, 48))
    assert answer.to_json()["target_location"] == {
        "pixel": list(scene.target_pixel),
        "image_size": [64, 48],
    }
    from inon.predict import PredictError

    with pytest.raises(PredictError, match="outside the 64x48 image"):
        predictor.predict(
            pre, post, grasped=GRASPED, target=TARGET, target_location=_pixel(63.6, 0)
        )


def test_inon_predict_takes_the_location_options(
    attention: Predictor, attention_model: Path, ycb_root: Path, scene: TwoObjects, tmp_path: Path
) -> None:
    base = ["--model", str(attention_model), "--root", str(ycb_root)]
    paths = write_scan_files(scene.cluttered, tmp_path)
    base += ["--grasped", GRASPED, "--target", TARGET]
    for which in ("pre", "post"):
        base += [
            f"--{which}",
            str(paths[f"{which}_color"]),
            f"--{which}",
            str(paths[f"{which}_depth"]),
        ]
    pre = read_scan([paths["pre_color"], paths["pre_depth"]], which="pre")
    post = read_scan([paths["post_color"], paths["post_depth"]], which="post")
    several = cli_predict([*base, "--min-confidence", "0.6"])
    assert several["abstained"] == SEVERAL_CANDIDATES
    assert several["decision"] == {"in": "abstain", "on": "abstain"}
    assert several["looked_at"]["source"] == "several candidates"
    u, v = scene.target_pixel
    point = _point(scene.target_pixel)
    for options, location in (
        (["--target-pixel", f"{u:g},{v:g}"], _pixel(u, v)),
        (["--target-box", f"{u - 2:g},{v - 2:g},{u + 3:g},{v + 3:g}"], None),
        (
            ["--target-point", location_fields(point)["target_point"]]
            + ["--intrinsics", ",".join(f"{x:g}" for x in INTRINSICS)],
            point,
        ),
    ):
        answer = cli_predict([*base, *options])
        assert answer["looked_at"]["source"] == "given" and answer["abstained"] is None
        if location is not None:
            expected = attention.predict(
                pre, post, grasped=GRASPED, target=TARGET, target_location=location
            )
            assert answer == attention.answer(expected)
    for options, message in (
        (["--target-box", "10,10,5,20"], "inverted or empty"),
        (["--target-point", "0,0,0.5"], "needs the intrinsics"),
        (["--target-pixel", "64,3"], "outside the 64x48 image"),
    ):
        result = CliRunner().invoke(inon_cli, ["predict", *base, *options])
        assert result.exit_code != 0 and message in result.output, result.output
        assert len(result.output.strip().splitlines()) <= 3
    shown = CliRunner().invoke(inon_cli, ["predict", "--help"], terminal_width=120).output
    for option in ("--target-pixel", "--target-box", "--target-point", "--intrinsics"):
        assert option in shown


def test_the_service_takes_the_location_as_form_fields(
    attention_service: str, attention: Predictor, scene: TwoObjects
) -> None:
    pre, post = scene.scans()
    location = _pixel(*scene.target_pixel)
    expected = attention.answer(
        attention.predict(pre, post, grasped=GRASPED, target=TARGET, target_location=location)
    )
    with InonClient(attention_service) as client:
        assert client.predict(pre, post, grasped=GRASPED, target=TARGET)["abstained"] == (
            SEVERAL_CANDIDATES
        )
        answer = client.predict(pre, post, grasped=GRASPED, target=TARGET, target_location=location)
        assert answer == expected
        point = _point(scene.target_pixel)
        by_point = client.predict(pre, post, grasped=GRASPED, target=TARGET, target_location=point)
        assert by_point["looked_at"] == expected["looked_at"]
        for fields, message in (
            ({"target_box": "1,1,0,4"}, "inverted or empty"),
            ({"target_pixel": "1,2", "target_box": "0,0,4,4"}, "not pixel and box"),
            ({"target_pixel": "99,3"}, "outside the 64x48 image"),
            ({"target_point": "0,0,-1", "intrinsics": "60,60,32,24"}, "behind the camera"),
        ):
            body, content_type = multipart_body(
                {"grasped": GRASPED, "target": TARGET, **fields}, _files(pre, post)
            )
            status, data = client.predict_multipart(body, content_type)
            assert status == 422 and message in json.loads(data)["error"], data
        status, data = client.request("GET", "/v1/openapi.json")
        schema = json.loads(data)
    form = schema["paths"]["/v1/predict"]["post"]["requestBody"]["content"]
    properties = form["multipart/form-data"]["schema"]["properties"]
    for name in ("target_pixel", "target_box", "target_point", "intrinsics"):
        assert properties[name]["description"] and properties[name]["examples"]


def _files(pre: Scan, post: Scan) -> list[tuple[str, str, bytes]]:
    files = []
    for which, scan in (("pre", pre), ("post", post)):
        color, depth, color_name, depth_name = encode_scan(scan)
        files += [(f"{which}_color", color_name, color), (f"{which}_depth", depth_name, depth)]
    return files


def test_batched_answers_with_locations_are_those_one_at_a_time(
    attention: Predictor, scene: TwoObjects
) -> None:
    pre, post = scene.scans()
    locations = [
        _pixel(*scene.target_pixel),
        _pixel(*scene.other_pixel),
        None,
        _point(scene.target_pixel),
        TargetLocation(box=scene.other_box, image_size=(64, 48)),
    ]

    async def together() -> list[Any]:
        batcher = Batcher(attention, max_batch=8)
        answers = await asyncio.gather(
            *(
                batcher.predict(pre, post, grasped=GRASPED, target=TARGET, target_location=at)
                for at in locations
            )
        )
        assert batcher.batches == 1
        return list(answers)

    for location, batched in zip(locations, asyncio.run(together()), strict=True):
        alone = attention.predict(
            pre, post, grasped=GRASPED, target=TARGET, target_location=location
        )
        assert batched == alone


def test_ros_triggers_carry_the_location(attention: Predictor, scene: TwoObjects) -> None:
    trigger = parse_trigger(
        json.dumps({"scan": "pre", "target_point": [0.01, 0.02, 0.5], "intrinsics": INTRINSICS})
    )
    assert trigger.target_location is not None
    assert trigger.target_location.located(64, 48) == TargetLocation(
        point_m=(0.01, 0.02, 0.5), intrinsics=INTRINSICS
    )
    for bad, message in (
        ({"scan": "pre", "target_pixel": [1]}, "2 numbers"),
        ({"scan": "pre", "target_point": [0, 0, 0.5]}, "needs the intrinsics"),
    ):
        with pytest.raises(Exception, match=message):
            parse_trigger(json.dumps(bad))

    answerer = DropAnswerer(attention, grasped=GRASPED, target=TARGET, frame_wait_s=0.1)
    t = scene.cluttered
    for stamp, rgb, depth in ((1.0, t.pre_rgb, t.pre_depth), (2.0, t.post_rgb, t.post_depth)):
        millimetres = np.nan_to_num(np.asarray(depth) * 1000.0).round().astype(np.uint16)
        answerer.on_color(image_message(np.asarray(rgb), stamp, "rgb8"))
        answerer.on_depth(image_message(millimetres, stamp, "16UC1"))
    u, v = scene.target_pixel
    answers: list[dict[str, Any]] = []
    for location in ({}, {"target_pixel": [u, v]}):
        assert answerer.on_trigger(json.dumps({"scan": "pre", "stamp": 1.5}), 9.0) is None
        post = {"scan": "post", "stamp": 2.5, "id": len(answers), **location}
        answer = answerer.on_trigger(json.dumps(post), 9.0)
        assert answer is not None and "error" not in answer, answer
        answers.append(answer)
    assert answers[0]["abstained"] == SEVERAL_CANDIDATES
    assert answers[1]["looked_at"]["source"] == "given" and answers[1]["p_on"] is not None
    outside = {"scan": "post", "stamp": 2.5, "target_pixel": [70, 3]}
    answerer.on_trigger(json.dumps({"scan": "pre", "stamp": 1.5}), 9.0)
    refused = answerer.on_trigger(json.dumps(outside), 9.0)
    assert refused is not None and "outside the 64x48 image" in refused["error"]
