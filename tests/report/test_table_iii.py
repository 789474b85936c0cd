"""The paper's Table III page: each model at its best dev seed, the test pairs where they
disagree, with the post scan, both objects' photos and expressions, both verdicts and truth."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from inon.data import load_objects
from inon.report import build_report
from inon.report.disagreements import OBJECT_ROW, best_seed, find_disagreements
from inon.report.results_reader import Experiment, load_experiment


def _record(records: list[dict[str, Any]], row: str, fold: str) -> dict[str, Any]:
    (found,) = [r for r in records if (r["row"], r["fold"], r["relation"]) == (row, fold, "in")]
    return found


def rig_disagreements(results: Path) -> list[tuple[str, str]]:
    """Rewrite robotpairs_ego.json (its documented format) so that, for IN, Ego's best dev
    seed is its second and Ego+L+V pre's its first, and at those seeds exactly the first two
    test pairs get different answers (Ego right, Ego+L+V pre wrong). The other seeds disagree
    everywhere, so picking the wrong seed shows. Returns the two pairs."""
    path = results / "robotpairs_ego.json"
    document = json.loads(path.read_text())
    records = document["records"]
    _record(records, "Ego", "dev")["honest"]["per_seed"] = [0.4, 0.9]
    _record(records, OBJECT_ROW, "dev")["honest"]["per_seed"] = [0.8, 0.3]
    ego_test, object_test = _record(records, "Ego", "test"), _record(records, OBJECT_ROW, "test")
    assert ego_test["pairs"] == object_test["pairs"]
    truth = [pair[2] for pair in ego_test["pairs"]]
    flipped = [1 - label for label in truth]
    ego_test["predictions"] = [flipped, truth]
    object_test["predictions"] = [flipped[:2] + truth[2:], truth]
    path.write_text(json.dumps(document))
    return [(g, t) for g, t, _ in ego_test["pairs"][:2]]


def test_best_seed_is_the_highest_dev_accuracy_first_on_ties() -> None:
    assert best_seed([0.5, 0.7, 0.7, 0.6]) == 1
    assert best_seed([0.9]) == 0


def test_disagreements_use_each_models_best_dev_seed(results_dir: Path) -> None:
    pairs = rig_disagreements(results_dir)
    experiment = load_experiment(results_dir / "robotpairs_ego.json")
    assert isinstance(experiment, Experiment)  # not some other result file
    groups = {group.relation: group for group in find_disagreements(experiment)}
    inside = groups["in"]
    assert (inside.ego_seed, inside.object_seed) == (2, 1)  # the run's seed numbers
    assert (inside.ego_dev, inside.object_dev) == (0.9, 0.8)
    assert [(d.grasped, d.target) for d in inside.items] == pairs
    for item in inside.items:
        assert item.ego == item.truth and item.with_objects == 1 - item.truth
    assert "on" in groups  # the ON models are compared too


def test_page_shows_scan_photos_expressions_verdicts_and_truth(
    results_dir: Path, trials_dir: Path, ycb_root: Path
) -> None:
    pairs = rig_disagreements(results_dir)
    md_path, html_path = build_report(results_dir, trials=trials_dir, data_root=ycb_root)
    page = html_path.read_text()
    table = page.split("id='table-iii'")[1].split("</section>")[0]
    objects = load_objects(ycb_root)
    assert "IN: 2 of 6 test pairs" in table
    for grasped, target in pairs:
        assert f"post scan of {grasped}#{target}#0" in table
        for name in (grasped, target):
            info = objects.resolve(name)
            assert f'alt="{name}"' in table  # the object's photo
            shown = info.expressions[:9]  # the first nine, as the paper
            assert " ".join(shown[0]) in table and " ".join(shown[-1]) in table
    assert table.count("class='verdict right'") >= 2  # Ego, right: blue
    assert table.count("class='verdict wrong'") >= 2  # Ego+L+V pre, wrong: red
    markdown = md_path.read_text()
    grasped, target = pairs[0]
    words = " ".join(objects.resolve(grasped).expressions[0])
    assert re.search(rf"\) {re.escape(grasped)}: _{re.escape(words)}, .*_ \|", markdown)
    assert "figures/scans/" in markdown
    assert (md_path.parent / "figures" / "objects" / f"{target}.jpg").is_file()
