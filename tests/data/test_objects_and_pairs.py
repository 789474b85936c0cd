"""The object table, All Pairs, Robot Pairs and human judgements, on the paper's real data."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from inon.data import (
    DataError,
    load_all_pairs,
    load_human_judgements,
    load_objects,
    load_robot_pairs,
)
from inon.data.stats import PAPER_TABLE_I, table_i
from inon.objects import ObjectTable, UnknownObjectError


def _copy_data(ycb_root: Path, dest: Path) -> Path:
    for sub in ("data/3class_object_split.json", "data/all_data.json", "src"):
        source = ycb_root / sub
        if source.is_dir():
            shutil.copytree(source, dest / sub)
        else:
            (dest / sub).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(source, dest / sub)
    return dest


def test_folds_and_containers_match_the_paper(objects: ObjectTable) -> None:
    assert len(objects) == 90
    for fold, (n, c) in {"train": (51, 17), "dev": (20, 5), "test": (19, 6)}.items():
        members = objects.in_fold(fold)
        assert (len(members), sum(o.is_container for o in members)) == (n, c)
    cup = objects.resolve("065-a_cups")
    assert cup.is_container and cup.fold == "test" and len(cup.expressions) == 9
    assert cup.image_paths[0].name == "065-a_cups.jpeg" and cup.image_paths[0].exists()


def test_unknown_name_lists_the_closest(objects: ObjectTable) -> None:
    with pytest.raises(UnknownObjectError) as info:
        objects.resolve("065-a_cup")
    assert "065-a_cups" in str(info.value) and info.value.suggestions[0] == "065-a_cups"
    assert objects.resolve("  065-a_cups ").name == "065-a_cups"


def test_all_pairs_counts_and_rounding(ycb_root: Path) -> None:
    pairs = load_all_pairs(ycb_root)
    sizes = {
        f: (len(pairs.get(f, "in")), len(pairs.get(f, "on"))) for f in ("train", "dev", "test")
    }
    assert sizes == {"train": (800, 2500), "dev": (100, 400), "test": (114, 361)}
    assert pairs.n_excluded["train"] == {"in": 67, "on": 101}
    assert {p.label for p in pairs.get("dev", "on")} == {0, 1}
    three = load_all_pairs(ycb_root, three_class=True)
    assert {p.label for p in three.get("dev", "on")} == {0, 1, 2}
    # maybe (1) rounds to no: the yes count is the same either way
    assert sum(p.label for p in pairs.get("dev", "on")) == sum(
        p.label == 2 for p in three.get("dev", "on")
    )


def test_robot_pairs_read_by_header_and_counted(ycb_root: Path, objects: ObjectTable) -> None:
    robot = load_robot_pairs(ycb_root, objects=objects)
    sizes = {
        f: (len(robot.get(f, "in")), len(robot.get(f, "on"))) for f in ("train", "dev", "test")
    }
    assert sizes == {"train": (196, 196), "dev": (47, 58), "test": (61, 61)}
    kinds: dict[str, int] = {}
    for row in robot.skipped:
        kinds[row.kind] = kinds.get(row.kind, 0) + 1
    assert kinds == {"not-run": 143, "note": 15, "partial": 2, "excluded": 4}
    # dev and test files put GT on before GT in: a known pair checks the columns are by name
    padlock = next(p for p in robot.pairs if (p.grasped, p.target) == ("038_padlock", "065-d_cups"))
    assert (padlock.label_on, padlock.label_in) == (1, 1)
    orange = next(p for p in robot.pairs if (p.grasped, p.target) == ("017_orange", "065-d_cups"))
    assert (orange.label_on, orange.label_in) == (1, 0)
    # a target that is no container gives no IN pair
    clamp = next(p for p in robot.pairs if p.target == "049_small_clamp")
    assert clamp.label_in is None


def test_robot_maybe_kept_on_request(ycb_root: Path, objects: ObjectTable) -> None:
    robot = load_robot_pairs(ycb_root, objects=objects, keep_maybe=True)
    assert {p.label_on for p in robot.get("dev", "on")} == {0, 1, 2}


def test_table_i(ycb_root: Path, objects: ObjectTable) -> None:
    rows = table_i(objects, load_all_pairs(ycb_root), load_robot_pairs(ycb_root, objects=objects))
    for row in rows:
        paper = PAPER_TABLE_I[row.fold]
        for column in ("objects", "containers", "all_in", "all_on"):
            assert getattr(row, column) == paper[column]
    assert (rows[1].robot_in, rows[1].robot_on) == (47, 58)


def test_human_judgements(ycb_root: Path, objects: ObjectTable) -> None:
    judgements = load_human_judgements(ycb_root, objects=objects)
    assert len(judgements) == 1932
    assert {j.answer for j in judgements} == {"in", "on", "no", "same"}
    assert {j.annotator for j in judgements} == {0, 1, 2}


def test_malformed_label_names_file_and_line(ycb_root: Path, tmp_path: Path) -> None:
    root = _copy_data(ycb_root, tmp_path / "d")
    path = root / "src/robo_exec_gt/dev.labels.csv"
    lines = path.read_text().splitlines()
    lines[1] = lines[1].replace(",5,y,n,", ",5,yes?,n,")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as info:
        load_robot_pairs(root)
    assert "dev.labels.csv" in str(info.value) and "line 2" in str(info.value)
    assert "'yes?'" in str(info.value)


def test_unknown_object_in_labels_names_the_file(ycb_root: Path, tmp_path: Path) -> None:
    root = _copy_data(ycb_root, tmp_path / "d")
    path = root / "src/robo_exec_gt/test.labels.csv"
    path.write_text(
        path.read_text().replace("023_wine_glass + 065-e_cups", "023_wine_glas + 065-e_cups", 1)
    )
    with pytest.raises(UnknownObjectError) as info:
        load_robot_pairs(root)
    assert "test.labels.csv" in str(info.value) and "023_wine_glass" in str(info.value)


def test_missing_column_and_bad_json(ycb_root: Path, tmp_path: Path) -> None:
    root = _copy_data(ycb_root, tmp_path / "d")
    path = root / "src/robo_exec_gt/train.labels.csv"
    path.write_text(path.read_text().replace("GT in", "GT_in", 1))
    with pytest.raises(DataError, match="missing column"):
        load_robot_pairs(root)
    split = root / "data/3class_object_split.json"
    split.write_text(split.read_text()[:1000])
    with pytest.raises(DataError) as info:
        load_objects(root)
    assert "3class_object_split.json" in str(info.value) and "not valid JSON" in str(info.value)


def test_missing_file_says_fetch(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="inon data fetch"):
        load_objects(tmp_path)


def test_object_in_two_folds_is_an_error(ycb_root: Path, tmp_path: Path) -> None:
    root = _copy_data(ycb_root, tmp_path / "d")
    split_path = root / "data/3class_object_split.json"
    split = json.loads(split_path.read_text())
    split["folds"]["dev"]["on"]["ob1"][0] = split["folds"]["train"]["on"]["ob1"][0]
    split_path.write_text(json.dumps(split))
    with pytest.raises(DataError, match="is in folds"):
        load_objects(root)
