"""What the simulated trials let any detector reach: O_G's visibility by fold and outcome, the
mask oracle, the ceiling the pair labels set, and a result's accuracy by visibility.

Inputs: the records of `inon sim visibility` (`inon.sim.visibility`) and the trial dataset
the same simulator wrote (for every trial's own outcome). Pairs are the Robot Pairs, each
labelled as `--labels trials` labels it (the majority of its trials' outcomes, a tie no).

- The mask oracle reads the true segmentation masks (`mask_features`: the share of O_G's
  visible 64x48 cells inside O_T's outline, 1 when O_G is not visible at all; O_G's visible
  size per outline; the share of O_G's silhouette seen) and answers with a depth-2 decision
  tree fitted on the train trials' own outcomes; it is then scored on dev and test, per trial
  and per pair (the measured trial of each pair against the pair's label). It knows where O_G
  is exactly, but not how deep: a detector with depth can beat it. It cannot tell an O_G
  resting on a closed top (a can) from one inside an open mouth, both inside O_T's outline,
  so the report gives a second oracle that also knows whether O_T's top is an open mouth
  (the simulator's catalog: what the pre scan's depth shows), the tighter bound of the two.
- The label ceiling: a detector right on every trial, voting over a pair's trials as the
  protocol does (majority, ties no), against the pair label. With the pair label the
  majority of its trials' outcomes it is 1.0 by construction (under the paper's rule, yes
  only when every trial is, each pair whose trials disagree could cost it).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NotRequired, TypedDict

import numpy as np

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS
from inon.data import RobotPairs
from inon.errors import InonError
from inon.objects.catalog import load_catalog
from inon.records import Record, RecordError, records_from_json
from inon.trials import TrialDataset
from inon.trials.index import IndexRow

VISIBILITY_BINS = ((0.0, 0.25), (0.25, 0.75), (0.75, 1.01))  # share of O_G's silhouette seen


class VisibilityError(InonError):
    """Visibility records that cannot be read or do not match the trials."""


@dataclass(frozen=True)
class PairTruth:
    fold: str
    label: int  # the pair's label (the majority of its trials', a tie no)
    trial_labels: tuple[int, ...]  # each trial's own outcome, trial order


class VisibilityBinJSON(TypedDict):
    visible_fraction: list[float]
    pairs: int
    accuracy: float | None


class AgreementBinJSON(TypedDict):
    pairs: str
    count: int
    accuracy: float | None


class VisibilityReportJSON(TypedDict):
    source: str
    render: str
    summary: list[dict[str, str | int | float]]  # `VisibilityRow`s, field for field
    oracle: dict[str, dict[str, object]]
    oracle_open: dict[str, dict[str, object]]
    ceiling: dict[str, dict[str, float]]
    accuracy_by_visibility: NotRequired[dict[str, list[VisibilityBinJSON]]]
    accuracy_by_agreement: NotRequired[dict[str, list[AgreementBinJSON]]]


@dataclass(frozen=True)
class VisibilityRow:
    """How much of O_G the post scan shows, over the measured trials of one fold and IN
    outcome: trials, how many show none of it, the mean visible share, O_G's mean pixels, the
    mean share of them inside O_T's outline, O_G's mean 64x48 cells and their inside share."""

    fold: str
    label_in: int
    trials: int
    not_visible: int
    visible_fraction: float
    pixels: float
    inside_pixel_share: float
    cells: float
    inside_cell_share: float


@dataclass(frozen=True)
class OracleFold:
    """A mask oracle on one fold: its trials, its accuracy on the trials' own outcomes and on
    their pairs' labels, and the majority class's (train's) accuracy on those labels."""

    trials: int
    trial_accuracy: float
    pair_accuracy: float
    majority_class: float


@dataclass(frozen=True)
class MaskOracle:
    """The depth-2 tree on the masks (`rule`, fitted on train), what it reads, and its
    figures on each fold that has measured trials."""

    relation: str
    rule: str
    reads: str
    folds: dict[str, OracleFold]

    def to_json(self) -> dict[str, object]:
        """The relation, rule and reads, then each fold's figures under the fold's name."""
        out: dict[str, object] = {
            "relation": self.relation,
            "rule": self.rule,
            "reads": self.reads,
        }
        return out | {fold: asdict(figures) for fold, figures in self.folds.items()}


@dataclass(frozen=True)
class VisibilityBin:
    """A result row's honest accuracy on the pairs whose measured trial shows a share of O_G
    in [low, high) (None when no pair is in the bin)."""

    low: float
    high: float
    pairs: int
    accuracy: float | None

    def to_json(self) -> VisibilityBinJSON:
        return {
            "visible_fraction": [self.low, self.high],
            "pairs": self.pairs,
            "accuracy": self.accuracy,
        }


@dataclass(frozen=True)
class AgreementBin:
    """A result row's honest accuracy on the pairs whose trials agree, or disagree (`pairs`
    names which), and how many there are."""

    pairs: str
    count: int
    accuracy: float | None

    def to_json(self) -> AgreementBinJSON:
        return {"pairs": self.pairs, "count": self.count, "accuracy": self.accuracy}


@dataclass(frozen=True)
class VisibilityReport:
    """What `inon experiment visibility` writes (visibility.json, by `to_json`): the summary
    by fold and outcome, both mask oracles and the label ceiling per relation, and with a
    result file each named row's accuracy by agreement and by visibility."""

    source: str
    render: str
    summary: tuple[VisibilityRow, ...]
    oracle: dict[str, MaskOracle]
    oracle_open: dict[str, MaskOracle]
    ceiling: dict[str, dict[str, float]]
    accuracy_by_visibility: dict[str, tuple[VisibilityBin, ...]] | None = None
    accuracy_by_agreement: dict[str, tuple[AgreementBin, ...]] | None = None

    def to_json(self) -> VisibilityReportJSON:
        out: VisibilityReportJSON = {
            "source": self.source,
            "render": self.render,
            "summary": [asdict(row) for row in self.summary],
            "oracle": {r: o.to_json() for r, o in self.oracle.items()},
            "oracle_open": {r: o.to_json() for r, o in self.oracle_open.items()},
            "ceiling": self.ceiling,
        }
        if self.accuracy_by_visibility is not None:
            out["accuracy_by_visibility"] = {
                title: [b.to_json() for b in bins]
                for title, bins in self.accuracy_by_visibility.items()
            }
        if self.accuracy_by_agreement is not None:
            out["accuracy_by_agreement"] = {
                title: [b.to_json() for b in bins]
                for title, bins in self.accuracy_by_agreement.items()
            }
        return out


def read_visibility(path: str | Path) -> list[dict[str, Any]]:
    """The per-trial records of an `inon sim visibility` JSON file."""
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        records = list(document["trials"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise VisibilityError(f"not a visibility file: {error}", path) from error
    return records


def _own_label(row: IndexRow, relation: str) -> int:
    label = row["label_in"] if relation == "in" else row["label_on"]
    if label is None:
        raise VisibilityError(f"trial {row['key']} has no {relation.upper()} label")
    return label


def pair_truths(
    dataset: TrialDataset, robot_pairs: RobotPairs, relation: str
) -> dict[tuple[str, str], PairTruth]:
    """Per Robot Pair of `relation` in the dataset: its fold, label and trials' outcomes."""
    rows: dict[tuple[str, str], list[IndexRow]] = {}
    for row in dataset.index:
        rows.setdefault((row["grasped"], row["target"]), []).append(row)
    out = {}
    for pair in robot_pairs.pairs:
        if pair.label(relation) is None or (pair.grasped, pair.target) not in rows:
            continue
        found = sorted(rows[(pair.grasped, pair.target)], key=lambda r: r["trial"])
        labels = tuple(_own_label(r, relation) for r in found)
        out[(pair.grasped, pair.target)] = PairTruth(pair.fold, _vote(labels), labels)
    return out


def _vote(labels: Sequence[int]) -> int:
    return int(2 * sum(labels) > len(labels))


def label_ceiling(truths: Mapping[tuple[str, str], PairTruth], fold: str) -> float:
    """Pair accuracy of a detector right on every trial, majority-voting per pair."""
    chosen = [t for t in truths.values() if t.fold == fold]
    if not chosen:
        return float("nan")
    return float(np.mean([_vote(t.trial_labels) == t.label for t in chosen]))


def inside_share(record: Mapping[str, Any]) -> float:
    """Share of O_G's visible 64x48 cells inside O_T's outline; 1 when none is visible."""
    cells = int(record["grasped_cells"])
    return 1.0 if cells == 0 else int(record["inside_cells"]) / cells


ORACLE_FEATURES = ("inside_share", "size_ratio", "visible_fraction", "target_open")


def mask_features(record: Mapping[str, Any], target_open: bool | None = None) -> tuple[float, ...]:
    """What the oracle reads of a trial's masks: the inside share of O_G's cells, O_G's visible
    cells per cell of O_T's outline (an O_G larger than the mouth lies across it, not in it),
    and the share of O_G's silhouette the post scan shows; with `target_open`, also whether
    O_T's top is an open mouth (1) or closed (0)."""
    outline = max(1, int(record["outline_pixels"]))
    masks = (
        inside_share(record),
        int(record["grasped_pixels"]) / outline,
        float(record["visible_fraction"]),
    )
    return masks if target_open is None else (*masks, float(target_open))


def open_targets(targets: Iterable[str]) -> dict[str, bool]:
    """Whether each target's top is an open mouth, from the simulator's built-in catalog."""

    catalog = load_catalog()
    return {name: catalog.resolve(name).opening is not None for name in dict.fromkeys(targets)}


@dataclass(frozen=True)
class Stump:
    """yes when x[feature] >= threshold (or < it, when `above` is False)."""

    feature: int
    threshold: float
    above: bool

    def __call__(self, x: np.ndarray) -> np.ndarray:
        side = x[:, self.feature] >= self.threshold
        return side if self.above else ~side


def _best_stump(x: np.ndarray, y: np.ndarray) -> tuple[Stump, float]:
    best, score = Stump(0, -np.inf, True), float(np.mean(y == 1))  # constant yes
    if 1 - score > score:
        best, score = Stump(0, np.inf, True), 1 - score  # constant no
    for feature in range(x.shape[1]):
        for threshold in np.unique(x[:, feature]):
            for above in (True, False):
                stump = Stump(feature, float(threshold), above)
                accuracy = float(np.mean(stump(x) == y))
                if accuracy > score + 1e-12:
                    best, score = stump, accuracy
    return best, score


@dataclass(frozen=True)
class MaskTree:
    """A depth-2 decision tree on `mask_features`: a root split, then one split per side."""

    root: Stump
    yes_side: Stump
    no_side: Stump

    def __call__(self, x: np.ndarray) -> np.ndarray:
        root = self.root(x)
        return np.where(root, self.yes_side(x), self.no_side(x))

    def describe(self) -> str:
        def text(stump: Stump) -> str:
            if not np.isfinite(stump.threshold):
                return "yes" if stump.threshold < 0 else "no"
            sign = ">=" if stump.above else "<"
            return f"{ORACLE_FEATURES[stump.feature]} {sign} {stump.threshold:.2f}"

        return f"if {text(self.root)}: {text(self.yes_side)} else: {text(self.no_side)}"


def fit_mask_tree(x: np.ndarray, y: np.ndarray) -> MaskTree:
    """The depth-2 tree fitted greedily for accuracy on these trials."""
    root, _ = _best_stump(x, y)
    side = root(x)
    children = []
    for chosen in (side, ~side):
        if chosen.any():
            children.append(_best_stump(x[chosen], y[chosen])[0])
        else:
            children.append(Stump(0, np.inf, True))
    return MaskTree(root, children[0], children[1])


def mask_oracle(
    records: Iterable[Mapping[str, Any]],
    truths: Mapping[tuple[str, str], PairTruth],
    relation: str,
    target_open: Mapping[str, bool] | None = None,
) -> MaskOracle:
    """The oracle's tree (fitted on train trials' own outcomes) and its accuracy per fold;
    with `target_open` (target -> its top is an open mouth) the tree reads that too."""
    by_fold: dict[str, list[tuple[float, ...]]] = {fold: [] for fold in FOLDS}
    for record in records:
        truth = truths.get((record["grasped"], record["target"]))
        if truth is None:
            continue
        own = int(record[f"label_{relation}"])
        opening = None if target_open is None else target_open[record["target"]]
        by_fold[truth.fold].append((*mask_features(record, opening), own, truth.label))
    if not by_fold["train"]:
        raise VisibilityError(f"no measured train trial of a {relation.upper()} Robot Pair")
    train = np.array(by_fold["train"])
    tree = fit_mask_tree(train[:, :-2], train[:, -2].astype(int))
    train_labels = train[:, -1]
    majority = float(train_labels.mean() >= 0.5)
    folds: dict[str, OracleFold] = {}
    for fold, rows in by_fold.items():
        if not rows:
            continue
        values = np.array(rows)
        predicted = tree(values[:, :-2])
        folds[fold] = OracleFold(
            trials=len(rows),
            trial_accuracy=float(np.mean(predicted == values[:, -2])),
            pair_accuracy=float(np.mean(predicted == values[:, -1])),
            majority_class=float(np.mean(values[:, -1] == majority)),
        )
    reads = "masks" if target_open is None else "masks + open mouth"
    return MaskOracle(relation, tree.describe(), reads, folds)


def visibility_summary(
    records: Iterable[Mapping[str, Any]], truths: Mapping[tuple[str, str], PairTruth]
) -> list[VisibilityRow]:
    """Per fold and IN outcome of the measured trial: how much of O_G the post scan shows."""
    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = {}
    for record in records:
        truth = truths.get((record["grasped"], record["target"]))
        if truth is not None:
            groups.setdefault((truth.fold, int(record["label_in"])), []).append(record)
    out = []
    for (fold, label), rows in sorted(groups.items()):
        inside_pixels = [
            r["inside_pixels"] / r["grasped_pixels"] for r in rows if r["grasped_pixels"]
        ]
        out.append(
            VisibilityRow(
                fold=fold,
                label_in=label,
                trials=len(rows),
                not_visible=sum(1 for r in rows if int(r["grasped_pixels"]) == 0),
                visible_fraction=float(np.mean([r["visible_fraction"] for r in rows])),
                pixels=float(np.mean([r["grasped_pixels"] for r in rows])),
                inside_pixel_share=float(np.mean(inside_pixels or [float("nan")])),
                cells=float(np.mean([r["grasped_cells"] for r in rows])),
                inside_cell_share=float(np.mean([inside_share(r) for r in rows])),
            )
        )
    return out


def _per_pair_correct(
    result_records: Iterable[Record], row: str, relation: str, fold: str
) -> tuple[tuple[tuple[str, str, int], ...], np.ndarray]:
    """The pairs of the result's record of (row, relation, fold), and per pair the share of
    seeds that predicted it right."""
    found = [r for r in result_records if (r.row, r.relation, r.fold) == (row, relation, fold)]
    record = found[0] if found else None
    if record is None or record.predictions is None or record.pairs is None:
        raise VisibilityError(f"no per-pair predictions of {row} {relation.upper()} on {fold}")
    predictions = np.array(record.predictions)  # (seeds, pairs)
    labels = np.array([int(p[2]) for p in record.pairs])
    return record.pairs, (predictions == labels[None]).mean(axis=0)


def read_result_records(path: str | Path) -> tuple[Record, ...]:
    """The records of an experiment's results file (robotpairs_ego.json), checked."""
    try:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
        return records_from_json(document["records"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        if isinstance(error, RecordError):
            raise VisibilityError(str(error), path) from None
        raise VisibilityError(f"not a results file: {error}", path) from error


def accuracy_by_visibility(
    result_records: Iterable[Record],
    records: Iterable[Mapping[str, Any]],
    row: str,
    relation: str,
    fold: str = "test",
) -> list[VisibilityBin]:
    """A result row's honest per-pair predictions (every seed), binned by how much of O_G the
    pair's measured trial shows: pairs and mean accuracy per bin."""
    pairs, correct = _per_pair_correct(result_records, row, relation, fold)
    fraction = {(r["grasped"], r["target"]): float(r["visible_fraction"]) for r in records}
    out = []
    for low, high in VISIBILITY_BINS:
        chosen = [
            i
            for i, p in enumerate(pairs)
            if (p[0], p[1]) in fraction and low <= fraction[(p[0], p[1])] < high
        ]
        accuracy = float(correct[chosen].mean()) if chosen else None
        out.append(VisibilityBin(low, min(high, 1.0), len(chosen), accuracy))
    return out


def accuracy_by_agreement(
    result_records: Iterable[Record],
    truths: Mapping[tuple[str, str], PairTruth],
    row: str,
    relation: str,
    fold: str = "test",
) -> list[AgreementBin]:
    """A result row's honest per-pair accuracy (every seed) on the pairs whose trials all
    agree, and on those whose trials disagree (labelled by the majority of their trials)."""
    pairs, correct = _per_pair_correct(result_records, row, relation, fold)
    out = []
    for name, mixed in (("trials agree", False), ("trials disagree", True)):
        chosen = [
            i
            for i, p in enumerate(pairs)
            if (p[0], p[1]) in truths and (len(set(truths[(p[0], p[1])].trial_labels)) > 1) == mixed
        ]
        accuracy = float(correct[chosen].mean()) if chosen else None
        out.append(AgreementBin(name, len(chosen), accuracy))
    return out


def render_markdown(report: VisibilityReport) -> str:
    """The report of `visibility_report` as markdown tables."""
    lines = [
        f"Visibility of O_G ({report.source}; {report.render}, the trial measured per "
        "pair), by fold and IN outcome:",
        "",
        "| fold | IN | trials | O_G not visible | visible share of O_G | O_G pixels | inside "
        "share (pixels) | O_G cells (64x48) | inside share (cells) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in report.summary:
        lines.append(
            f"| {row.fold} | {row.label_in} | {row.trials} | {row.not_visible} | "
            f"{row.visible_fraction:.2f} | {row.pixels:.0f} | "
            f"{row.inside_pixel_share:.2f} | {row.cells:.1f} | "
            f"{row.inside_cell_share:.2f} |"
        )
    lines += [
        "",
        "Mask oracles (a depth-2 tree on what the true masks say: inside share of O_G's "
        "64x48 cells, O_G's size per outline, visible share; the second also whether O_T's "
        "top is an open mouth, as the pre scan's depth shows; fitted on train trials' own "
        "outcomes), scored on the measured trial of each pair; the pair-label ceiling (every "
        "trial right, majority vote over all trials of a pair); MC (train's majority class):",
        "",
        "| relation | oracle reads | oracle rule | fold | oracle, trials | oracle, pairs "
        "| label ceiling | MC |",
        "|---|---|---|---|---:|---:|---:|---:|",
    ]
    for oracle in (*report.oracle.values(), *report.oracle_open.values()):
        relation = oracle.relation
        for fold in EVAL_FOLDS:
            if fold in oracle.folds:
                found = oracle.folds[fold]
                lines.append(
                    f"| {relation} | {oracle.reads} | {oracle.rule} | {fold} | "
                    f"{found.trial_accuracy:.3f} | {found.pair_accuracy:.3f} | "
                    f"{report.ceiling[relation][fold]:.3f} | {found.majority_class:.3f} |"
                )
    for title, agreement in (report.accuracy_by_agreement or {}).items():
        lines += ["", f"Accuracy by agreement of a pair's trials, {title} (test, honest):", ""]
        lines += ["| pairs | count | accuracy |", "|---|---:|---:|"]
        for split in agreement:
            accuracy = "—" if split.accuracy is None else f"{split.accuracy:.3f}"
            lines.append(f"| {split.pairs} | {split.count} | {accuracy} |")
    for title, bins in (report.accuracy_by_visibility or {}).items():
        lines += ["", f"Accuracy by visibility, {title} (test pairs, honest protocol):", ""]
        lines += ["| visible share of O_G | pairs | accuracy |", "|---|---:|---:|"]
        for part in bins:
            accuracy = "—" if part.accuracy is None else f"{part.accuracy:.3f}"
            lines.append(f"| {part.low:.2f}–{part.high:.2f} | {part.pairs} | {accuracy} |")
    return "\n".join(lines) + "\n"


def visibility_report(
    visibility_path: str | Path,
    dataset_path: str | Path,
    robot_pairs: RobotPairs,
    result_path: str | Path | None = None,
    rows: Sequence[str] = (),
    target_open: Mapping[str, bool] | None = None,
) -> VisibilityReport:
    """Summary, the two mask oracles and label ceiling per relation, and (with a result file
    of the egocentric experiment) each named row's test accuracy by visibility.
    `target_open` (target -> open mouth) defaults to the simulator's built-in catalog."""
    records = read_visibility(visibility_path)
    if not records:
        raise VisibilityError("no trial in the visibility file", visibility_path)
    dataset = TrialDataset.open(dataset_path)
    opened = open_targets(r["target"] for r in records) if target_open is None else target_open
    truths = {relation: pair_truths(dataset, robot_pairs, relation) for relation in RELATIONS}
    report = VisibilityReport(
        source=str(visibility_path),
        render=f"{records[0]['width']}x{records[0]['height']}",
        summary=tuple(visibility_summary(records, truths["on"])),
        oracle={r: mask_oracle(records, truths[r], r) for r in RELATIONS},
        oracle_open={r: mask_oracle(records, truths[r], r, opened) for r in RELATIONS},
        ceiling={r: {f: label_ceiling(truths[r], f) for f in FOLDS} for r in RELATIONS},
    )
    if result_path is None:
        return report
    result = read_result_records(result_path)
    by_visibility = {
        f"{row} {relation.upper()}": tuple(accuracy_by_visibility(result, records, row, relation))
        for row in rows
        for relation in RELATIONS
    }
    by_agreement = {
        f"{row} {relation.upper()}": tuple(
            accuracy_by_agreement(result, truths[relation], row, relation)
        )
        for row in rows
        for relation in RELATIONS
    }
    return replace(report, accuracy_by_visibility=by_visibility, accuracy_by_agreement=by_agreement)
