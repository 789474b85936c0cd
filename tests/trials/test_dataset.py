from __future__ import annotations

import hashlib
import json
import multiprocessing
from pathlib import Path

import numpy as np
import pytest

from inon.trials import Trial, TrialDataset, TrialsError, pool
from trialcases import make_trial


def assert_same_trial(a: Trial, b: Trial) -> None:
    assert (a.key, a.intrinsics, a.label_in, a.label_on, a.source) == (
        b.key,
        b.intrinsics,
        b.label_in,
        b.label_on,
        b.source,
    )
    for name in ("pre_rgb", "post_rgb", "pre_depth", "post_depth"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_round_trip_full_dataset_with_lazy_reads(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds", resolution="full")
    trials = [make_trial(trial=n, seed=n, label_in=None if n == 2 else 1) for n in range(3)]
    other = make_trial(grasped="077_rubiks_cube", target="065-a_cups", trial=1, intrinsics=None)
    dataset.add(trials[0])
    assert dataset.add_many([*trials[1:], other]) == [t.key for t in [*trials[1:], other]]

    reopened = TrialDataset.open(tmp_path / "ds")
    assert len(reopened) == 4 and reopened.resolution == "full"
    assert trials[1].key in reopened and "x#y#0" not in reopened
    for trial in [*trials, other]:
        assert_same_trial(reopened[trial.key], trial)
    assert reopened.pairs() == {
        ("065-a_cups", "063-f_marbles"): [t.key for t in trials],
        ("077_rubiks_cube", "065-a_cups"): [other.key],
    }
    row = next(r for r in reopened.index if r["key"] == trials[2].key)
    assert row == {
        "key": trials[2].key,
        "grasped": "065-a_cups",
        "target": "063-f_marbles",
        "trial": 2,
        "label_in": None,
        "label_on": 0,
        "source": "sim:seed=0",
        "height": 480,
        "width": 640,
        "sha256": hashlib.sha256(reopened.trial_path(trials[2].key).read_bytes()).hexdigest(),
    }
    index = json.loads((tmp_path / "ds" / "index.json").read_text())
    assert (index["format"], index["version"], index["resolution"]) == ("inon-trials", 1, "full")
    assert_same_trial(reopened.get(other.key, pooled=True), pool(other))


def test_pooled_dataset_refuses_full_frames_and_keeps_pooled_ones(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "pooled", resolution="pooled")
    full = make_trial()
    with pytest.raises(TrialsError, match="pooled dataset"):
        dataset.add(full)
    dataset.add(pool(full))
    stored = TrialDataset.open(tmp_path / "pooled")[full.key]
    assert (stored.height, stored.width) == (48, 64)
    assert_same_trial(stored, pool(full))


def test_duplicate_keys_add_nothing_unless_overwrite(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.add(make_trial(trial=0, height=20, width=20))
    before = (tmp_path / "ds" / "index.json").read_bytes()
    with pytest.raises(TrialsError, match="already in the dataset"):
        dataset.add_many(
            [make_trial(trial=1, height=20, width=20), make_trial(trial=0, height=20, width=20)]
        )
    with pytest.raises(TrialsError, match="given twice"):
        dataset.add_many([make_trial(trial=5, height=20, width=20)] * 2)
    assert (tmp_path / "ds" / "index.json").read_bytes() == before
    assert len(TrialDataset.open(tmp_path / "ds")) == 1
    dataset.add(make_trial(trial=0, height=20, width=20, label_on=1), overwrite=True)
    assert TrialDataset.open(tmp_path / "ds")[make_trial(trial=0).key].label_on == 1


def test_create_refuses_an_existing_dataset_unless_exist_ok(tmp_path: Path) -> None:
    TrialDataset.create(tmp_path / "ds", resolution="pooled")
    with pytest.raises(TrialsError, match="already exists"):
        TrialDataset.create(tmp_path / "ds", resolution="pooled")
    assert TrialDataset.create(tmp_path / "ds", "pooled", exist_ok=True).resolution == "pooled"
    with pytest.raises(TrialsError, match="resolution 'pooled'"):
        TrialDataset.create(tmp_path / "ds", "full", exist_ok=True)


def test_newer_format_version_is_refused_with_a_clear_message(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.add(make_trial(height=10, width=10))
    index_path = tmp_path / "ds" / "index.json"
    index = json.loads(index_path.read_text())
    index["version"] = 2
    index_path.write_text(json.dumps(index))
    with pytest.raises(TrialsError, match="version 2, newer than this inon reads") as error:
        TrialDataset.open(tmp_path / "ds")
    assert error.value.path == index_path


@pytest.mark.parametrize("damage", ["missing", "truncated", "other_key"])
def test_damaged_trial_files_are_reported_with_their_path(tmp_path: Path, damage: str) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    trial = make_trial(height=10, width=10)
    dataset.add(trial)
    file = dataset.trial_path(trial.key)
    if damage == "missing":
        file.unlink()
    elif damage == "truncated":
        file.write_bytes(file.read_bytes()[:100])
    else:
        dataset.trial_path("z#z#0").write_bytes(file.read_bytes())
        index_path = tmp_path / "ds" / "index.json"
        index = json.loads(index_path.read_text())
        index["trials"][0].update(key="z#z#0", grasped="z", target="z")
        index_path.write_text(json.dumps(index))
        dataset.refresh()
        file = dataset.trial_path("z#z#0")
    with pytest.raises(TrialsError) as error:
        dataset[dataset.keys()[0]]
    assert error.value.path == file


def test_not_a_dataset_is_reported(tmp_path: Path) -> None:
    with pytest.raises(TrialsError, match="index.json is missing"):
        TrialDataset.open(tmp_path)
    (tmp_path / "index.json").write_text("{not json")
    with pytest.raises(TrialsError, match="unreadable index"):
        TrialDataset.open(tmp_path)


def _add_from_process(path: str, first_trial: int) -> None:
    dataset = TrialDataset.open(path)
    for number in range(first_trial, first_trial + 5):
        dataset.add(make_trial(trial=number, height=8, width=8, seed=number))


def test_writers_in_several_processes_merge_their_trials(tmp_path: Path) -> None:
    TrialDataset.create(tmp_path / "ds")
    context = multiprocessing.get_context("spawn")
    workers = [
        context.Process(target=_add_from_process, args=(str(tmp_path / "ds"), start))
        for start in (0, 5, 10)
    ]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(timeout=60)
        assert worker.exitcode == 0
    assert sorted(r["trial"] for r in TrialDataset.open(tmp_path / "ds").index) == list(range(15))


def test_store_then_register_separates_file_writes_from_the_index(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    trial = make_trial(height=10, width=10)
    row = dataset.store(trial)
    assert trial.key not in TrialDataset.open(tmp_path / "ds")
    dataset.register([row])
    assert_same_trial(TrialDataset.open(tmp_path / "ds")[trial.key], trial)
    with pytest.raises(TrialsError, match="store\\(\\) it first"):
        dataset.register([{**row, "key": "q#q#1"}])


def test_the_producer_record_survives_every_index_write_and_refuses_others(
    tmp_path: Path,
) -> None:
    path = tmp_path / "ds"
    dataset = TrialDataset.create(path)
    made = {"kind": "maker", "physics": {"gap": 0.03, "mass": 1.0}, "version": "1"}
    dataset.claim_producer(made, ["kind", "physics"])
    dataset.claim_producer({**made, "version": "2"}, ["kind", "physics"])  # not compared
    dataset.add(make_trial(trial=0))
    stored = dataset.store(make_trial(trial=1))
    dataset.register([stored])  # a journal append
    dataset.compact()
    assert TrialDataset.open(path).producer == made
    other = {**made, "physics": {"gap": 0.01, "mass": 1.0}}
    with pytest.raises(TrialsError, match=r"ds: was made with other settings \(physics\.gap: "):
        TrialDataset.open(path).claim_producer(other, ["kind", "physics"])
    (path / "index.json").unlink()
    with pytest.raises(TrialsError, match="index.json is missing but trials/ holds trial files"):
        TrialDataset.open(path)
    repaired, _ = TrialDataset.repair(path)
    # producer.json kept a copy: the repaired set can still be resumed with its settings
    assert repaired.producer == made and len(repaired) == 2
    repaired.claim_producer(made, ["kind", "physics"])
    (path / "index.json").unlink()
    (path / "producer.json").unlink()
    repaired, _ = TrialDataset.repair(path)
    assert repaired.producer is None and len(repaired) == 2  # both records gone
    with pytest.raises(TrialsError, match="record no settings"):
        repaired.claim_producer(made, ["kind"])
    index = json.loads((path / "index.json").read_text())
    index["producer"] = made
    (path / "index.json").write_text(json.dumps(index))
    again, _ = TrialDataset.repair(path)
    assert again.producer == made  # a readable old index's record is kept
    index["producer"] = "made by hand"
    (path / "index.json").write_text(json.dumps(index))
    with pytest.raises(TrialsError, match='"producer" must be a JSON object'):
        TrialDataset.open(path)


def test_a_target_location_and_domain_values_round_trip_and_old_trials_stay_version_1(
    tmp_path: Path,
) -> None:
    from inon.trials import TargetLocation
    from inon.trials.trialfile import encode_trial

    plain = make_trial(height=10, width=10)
    location = TargetLocation(
        pixel=(320.5, 240.0),
        box=(300, 220, 341, 260),
        point_m=(0.0, 0.01, 0.45),
        image_size=(640, 480),
    )
    located = plain.replace(
        trial=1, target_location=location, domains={"clutter": 2, "sensor": "d435"}
    )
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.add_many([plain, located])
    reopened = TrialDataset.open(tmp_path / "ds")
    assert reopened[plain.key].target_location is None and reopened[plain.key].domains is None
    found = reopened[located.key]
    assert found.target_location == location and found.domains == {"clutter": 2, "sensor": "d435"}
    assert_same_trial(found, located)
    # A trial without the new fields is written as the first version, byte for byte as before.
    with np.load(tmp_path / "ds" / "trials" / f"{plain.key}.npz") as archive:
        assert json.loads(archive["meta"].tobytes())["version"] == 1
    assert encode_trial(plain) == encode_trial(plain.replace())
    with np.load(tmp_path / "ds" / "trials" / f"{located.key}.npz") as archive:
        assert json.loads(archive["meta"].tobytes())["version"] == 2


def test_a_target_location_is_validated() -> None:
    from inon.trials import TargetLocation

    with pytest.raises(TrialsError, match="needs a pixel, a box or a 3D point"):
        TargetLocation()
    with pytest.raises(TrialsError, match="needs the image size"):
        TargetLocation(pixel=(1.0, 2.0))
    with pytest.raises(TrialsError, match="in front of the camera"):
        TargetLocation(point_m=(0.0, 0.0, -1.0))
    with pytest.raises(TrialsError, match="u_min, v_min, u_max, v_max"):
        TargetLocation(box=(5, 5, 1, 1), image_size=(640, 480))
    with pytest.raises(TrialsError, match="domains must map"):
        make_trial(height=10, width=10).replace(domains={"clutter": [1]})
