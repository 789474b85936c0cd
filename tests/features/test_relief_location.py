"""Where M_att looks: the target location a robot gives, the candidates it finds without one,
and the box it reports in the colour image's pixels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inon.features.relief import (
    CHANNEL_NAMES,
    MIN_CANDIDATE_CELLS,
    OUTLINE_MIN_HEIGHT_M,
    WINDOW,
    LookedAt,
    aimed_location,
    footprint_components,
    given_relief,
    located_relief,
    relief_features,
    table_depth,
    target_footprint,
    trial_relief,
)
from inon.sim.runner import SimConfig, TrialSimulator
from inon.trials import POOL_FACTOR, Trial, TrialsError
from inon.trials.location import (
    TargetLocation,
    in_image,
    location_fields,
    parse_location,
    parse_numbers,
)
from targetcases import TwoObjects, two_objects

OUTLINE = CHANNEL_NAMES.index("target_outline")
SMALL = (64, 48)


def pixel(u: float, v: float, size: tuple[int, int] = SMALL) -> TargetLocation:
    return TargetLocation(pixel=(u, v), image_size=size)


def box(u0: float, v0: float, u1: float, v1: float) -> TargetLocation:
    return TargetLocation(box=(u0, v0, u1, v1), image_size=SMALL)


MOUTH = CHANNEL_NAMES.index("target_mouth")


@pytest.fixture(scope="module")
def scene() -> TwoObjects:
    return two_objects(full_res=False)


def _relief(trial: Trial, location: TargetLocation | None = None) -> tuple[np.ndarray, LookedAt]:
    return located_relief(
        trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth, location
    )


def _overlap(a: tuple[int, ...], b: tuple[int, ...]) -> float:
    width = min(a[2], b[2]) - max(a[0], b[0])
    height = min(a[3], b[3]) - max(a[1], b[1])
    inter = max(width, 0) * max(height, 0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union


def test_one_object_is_found_and_its_numbers_are_relief_features(scene: TwoObjects) -> None:
    trial = scene.alone
    features, looked = located_relief(
        trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth
    )
    assert (
        features.tobytes()
        == relief_features(
            trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth
        ).tobytes()
    )
    assert looked.source == "found" and len(looked.candidates) == 1
    assert looked.footprint == looked.candidates[0]
    given, at = _relief(trial, pixel(*scene.target_pixel))
    assert at.source == "given" and at.box == looked.box  # the very window ...
    assert given.tobytes() == features.tobytes()  # ... and input


def test_two_objects_are_several_candidates_until_the_location_is_given(
    scene: TwoObjects,
) -> None:
    _, looked = _relief(scene.cluttered)
    assert looked.source == "several candidates" and looked.footprint is None
    assert len(looked.candidates) == 2
    _, alone = _relief(scene.alone)
    assert alone.footprint in looked.candidates  # the bowl's outline, as without the box
    assert max(_overlap(box, scene.other_box) for box in looked.candidates) > 0.5

    features, on_bowl = _relief(scene.cluttered, pixel(*scene.target_pixel))
    assert (on_bowl.source, on_bowl.box, on_bowl.footprint) == ("given", alone.box, alone.footprint)
    uncluttered, _ = _relief(scene.alone)
    # The box stands outside the bowl's window: the same input but for the rows' table depths,
    # which the box moves by up to a millimetre (relief x 10: 0.01), and a mouth cell so moved.
    assert np.array_equal(features[OUTLINE], uncluttered[OUTLINE])
    assert np.abs(features - uncluttered)[:MOUTH].max() < 0.02
    assert (features[MOUTH] != uncluttered[MOUTH]).sum() <= 2

    features, on_box = _relief(scene.cluttered, pixel(*scene.other_pixel))
    assert on_box.source == "given" and on_box.footprint is not None
    assert _overlap(on_box.footprint, scene.other_box) > 0.5
    u0, v0, u1, v1 = on_box.box
    assert u0 <= on_box.footprint[0] and on_box.footprint[2] <= u1
    assert v0 <= on_box.footprint[1] and on_box.footprint[3] <= v1
    assert features[OUTLINE].sum() < uncluttered[OUTLINE].sum()  # the box, not the bowl

    # a box around the gelatin box, and a 3D point that projects into it, name it too
    _, by_box = _relief(scene.cluttered, box(*scene.other_box))
    assert by_box.footprint == on_box.footprint
    fx = fy = 61.5
    cx, cy = 31.5, 23.5
    z = 0.6
    u, v = scene.other_pixel
    point = TargetLocation(
        point_m=((u - cx) * z / fx, (v - cy) * z / fy, z), intrinsics=(fx, fy, cx, cy)
    )
    _, by_point = _relief(scene.cluttered, point)
    assert by_point == on_box
    # the location the simulator records (in the full-size image) names the bowl
    assert scene.cluttered.target_location is not None
    assert scene.cluttered.target_location.image_size == (640, 480)
    _, recorded = _relief(scene.cluttered, scene.cluttered.target_location)
    assert (recorded.box, recorded.footprint) == (alone.box, alone.footprint)


def test_a_location_where_nothing_stands_looks_there_without_an_outline(
    scene: TwoObjects,
) -> None:
    features, looked = _relief(scene.cluttered, pixel(63, 0))
    assert looked.source == "given" and looked.footprint is None
    assert looked.box == (32, 0, 64, 32)  # centred there, kept inside the scan
    assert features[OUTLINE].sum() == 0


def test_components_are_8_connected_in_reading_order() -> None:
    mask = np.zeros((6, 8), bool)
    mask[0, 5:7] = True
    mask[1, 4] = True  # meets the first run at a corner: one part
    mask[3:5, 0:2] = True
    mask[5, 7] = True
    labels, sizes = footprint_components(mask)
    assert labels[0, 5] == labels[1, 4] == 1 and labels[3, 0] == 2 and labels[5, 7] == 3
    assert sizes.tolist() == [48 - 8, 3, 4, 1]
    assert np.array_equal(labels > 0, mask)


@pytest.mark.parametrize(
    ("location", "message"),
    [
        (pixel(640, 10, (640, 480)), "outside the 640x480 image"),
        (pixel(-1, 10, (640, 480)), "outside the 640x480 image"),
        (TargetLocation(box=(0, 0, 641, 10), image_size=(640, 480)), "outside the 640x480"),
        (TargetLocation(box=(5, 5, 5, 9), image_size=(640, 480)), "or empty"),
        (TargetLocation(point_m=(1.0, 0, 0.5), intrinsics=(600, 600, 320, 240)), "projects to"),
        (TargetLocation(point_m=(0.0, 0, 0.5)), "needs the intrinsics"),
        (pixel(3, 3, (100, 100)), "do not scale to"),
    ],
)
def test_a_location_outside_the_image_is_refused(location: TargetLocation, message: str) -> None:
    with pytest.raises(TrialsError, match=message):
        in_image(location, 640, 480)


def test_a_full_size_location_lands_on_the_pooled_cell_it_covers() -> None:
    assert in_image(pixel(349.5, 229.5, (640, 480)), 64, 48) == in_image(pixel(34.5, 22.5), 64, 48)
    found = in_image(TargetLocation(box=(100, 50, 200, 150), image_size=(640, 480)), 64, 48)
    assert found.box == (10, 5, 20, 15)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"pixel": "nan,3"}, "finite"),
        ({"pixel": "1,2,3"}, r"2 numbers \(U,V\)"),
        ({"pixel": "a,b"}, "numbers separated by commas"),
        ({"box": "10,10,5,20"}, "inverted or empty"),
        ({"box": "10,10,20,10"}, "inverted or empty"),
        ({"point": "0,0,-0.5", "intrinsics": "600,600,320,240"}, "behind the camera"),
        ({"point": "0,0,0.5"}, "needs the intrinsics"),
        ({"point": "0,0,0.5", "intrinsics": "0,600,320,240"}, "FX and FY must be positive"),
        ({"pixel": "1,2", "box": "0,0,4,4"}, "give one target location, not pixel and box"),
        ({"pixel": "1,2", "intrinsics": "600,600,320,240"}, "with a target point only"),
        ({"intrinsics": "600,600,320,240"}, "give the point X,Y,Z too"),
    ],
)
def test_bad_locations_are_refused_in_one_line(fields: dict[str, str], message: str) -> None:
    with pytest.raises(TrialsError, match=message) as caught:
        parse_location(**fields)
    assert "\n" not in str(caught.value)


def test_locations_round_trip_through_json_and_fields() -> None:
    for location in (
        pixel(1.5, 2),
        box(0, 1, 2, 3),
        TargetLocation(point_m=(0.1, -0.2, 0.6), intrinsics=(615.0, 615.5, 320.5, 240.5)),
    ):
        assert TargetLocation.from_json(location.to_json()) == location
        fields = {
            key.removeprefix("target_"): value for key, value in location_fields(location).items()
        }
        request = parse_location(**fields)
        size = location.image_size or (640, 480)
        assert request is not None and request.located(*size) == location
    assert parse_numbers("x", " 1, 2.5 ", 2) == (1.0, 2.5)
    assert parse_location() is None


def _block_scene(
    top: int, left: int, height: int, width: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """640x480 scans of a flat table 0.6 m away with a 7 cm block on it (pixels)."""
    rgb = np.full((480, 640, 3), 120, np.uint8)
    depth = np.full((480, 640), 0.6, np.float32)
    depth[top : top + height, left : left + width] = 0.53
    post = depth.copy()
    return rgb, rgb.copy(), depth, post


@settings(max_examples=40, deadline=None)
@given(
    top=st.integers(0, 480 - 40),
    left=st.integers(0, 640 - 40),
    height=st.integers(40, 200),
    width=st.integers(40, 200),
    share=st.tuples(st.floats(0, 0.999), st.floats(0, 0.999)),
)
def test_the_box_maps_the_window_back_to_full_size_pixels(
    top: int, left: int, height: int, width: int, share: tuple[float, float]
) -> None:
    height, width = min(height, 480 - top), min(width, 640 - left)
    scans = _block_scene(top, left, height, width)
    u = left + share[0] * (width - 1)  # a pixel of the block: where the robot aimed
    v = top + share[1] * (height - 1)
    features, looked = located_relief(*scans, pixel(u, v, (640, 480)))
    u0, v0, u1, v1 = looked.box
    assert (u1 - u0, v1 - v0) == (WINDOW * POOL_FACTOR,) * 2
    assert u0 >= 0 and v0 >= 0 and u1 <= 640 and v1 <= 480
    assert u0 % POOL_FACTOR == 0 and v0 % POOL_FACTOR == 0
    # The footprint the window holds is that of the full-size pixels inside the box, pooled.
    crop = scans[2][v0:v1, u0:u1].astype(np.float64)
    crop = crop.reshape(WINDOW, POOL_FACTOR, WINDOW, POOL_FACTOR).mean(axis=(1, 3))
    assert np.array_equal(features[OUTLINE] > 0.5, 0.6 - crop > 0.01)
    # ... and the target's box is the raised cells' bounds in full-size pixels
    pooled = scans[2].astype(np.float64).reshape(48, POOL_FACTOR, 64, POOL_FACTOR).mean((1, 3))
    rows, cols = np.nonzero(0.6 - pooled > 0.01)
    if len(rows) >= MIN_CANDIDATE_CELLS:
        assert looked.source == "given"
        assert looked.footprint == (
            cols.min() * POOL_FACTOR,
            rows.min() * POOL_FACTOR,
            (cols.max() + 1) * POOL_FACTOR,
            (rows.max() + 1) * POOL_FACTOR,
        )
        fu0, fv0, fu1, fv1 = looked.footprint
        assert u0 <= fu0 and fu1 <= u1 and v0 <= fv0 and fv1 <= v1  # the window holds it


def test_one_object_standing_out_in_parts_is_one_candidate() -> None:
    """Scissors' blades and handles stand out of the table a cell apart (what lies between is
    under 1 cm high): one candidate target, not two to abstain over."""
    with TrialSimulator(SimConfig(width=64, height=48)) as simulator:
        trial, _ = simulator.simulate("076_timer", "037_scissors", 5)
    relief = table_depth(trial.pre_depth[None])[0] - trial.pre_depth
    _, sizes = footprint_components(target_footprint((relief > OUTLINE_MIN_HEIGHT_M)[None])[0])
    assert (sizes[1:] >= MIN_CANDIDATE_CELLS).sum() >= 2  # apart, cell by cell
    _, looked = _relief(trial)
    assert looked.source == "found" and len(looked.candidates) == 1


def test_a_trials_recorded_location_puts_the_window_on_its_target(scene: TwoObjects) -> None:
    recorded = scene.cluttered.target_location
    assert recorded is not None and recorded.box is not None
    aimed = aimed_location(recorded)
    # what a robot aiming at O_T knows: its centre, not the box of its visible pixels
    assert aimed == TargetLocation(pixel=recorded.pixel, image_size=(640, 480))
    given = given_relief(scene.cluttered)
    at_aim, _ = _relief(scene.cluttered, aimed)
    assert given.tobytes() == at_aim.tobytes()
    alone = trial_relief(scene.alone)
    assert np.array_equal(given[OUTLINE], alone[OUTLINE])  # the bowl, as without the box
    # found in the pre scan, the footprint is both objects' and the window lies between them
    assert not np.array_equal(trial_relief(scene.cluttered)[OUTLINE], alone[OUTLINE])
    # a trial that records no location: found
    bare = scene.alone.replace(target_location=None)
    assert given_relief(bare).tobytes() == trial_relief(scene.alone).tobytes()


def test_an_aim_outside_the_image_falls_back_to_the_visible_box() -> None:
    size = (640, 480)
    outside = TargetLocation(pixel=(-20.0, 100.0), box=(0.0, 80.0, 40.0, 120.0), image_size=size)
    assert aimed_location(outside) == TargetLocation(box=(0.0, 80.0, 40.0, 120.0), image_size=size)
    assert aimed_location(TargetLocation(pixel=(700.0, 10.0), image_size=size)) is None
