"""Robustness to held-out shifts: how a detector trained in one set of domains answers on
trial sets drawn from others, beside its figure on its own domain and each set's majority
class.

Each test set is a trial dataset (e.g. made with `inon sim run` and domain options: another
camera pose, sensor, clutter, ...); only its test-fold Robot Pairs are used, so no object a
detector trained or chose its epoch on is tested. A detector is either trained here on a
training set (its train pairs; each seed's weights from the epoch with the best accuracy on
that set's dev pairs, the honest protocol: nothing is chosen on a test set) or loaded from a
saved model folder (`inon experiment train-model`), answered through `inon.predict.Predictor`
as `inon predict` answers. Its in-domain figure is the test fold of its own training set.

Per detector, test set and relation: the pair accuracy (each pair's answer the majority vote
of its trials', as training scores it) per seed, mean and std, and the trial accuracy; per
set, the majority class (the accuracy of always giving that set's more common answer); and
the trials each detector got most wrong, with the window it looked at (`attention_box`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from inon.choices import RELATIONS, EvalFold, LabelSource, Locations, Relation
from inon.data.readings import read_on
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import row_model
from inon.experiments.studies.robustness_records import (
    Cell,
    Detector,
    HardTrial,
    Majority,
    RobustnessResults,
    SetKind,
    TestSet,
    majority_text,
)
from inon.experiments.tables.egocentric.examples import (
    example_arrays,
    labelled_examples,
    load_trial_features,
)
from inon.experiments.tables.egocentric.matching import (
    MatchedPair,
    match_robot_pairs,
    relabel_from_trials,
    trial_labels,
)
from inon.experiments.tables.egocentric.tables import MODEL_ROWS
from inon.features.relief import (
    OUTLINE_MIN_HEIGHT_M,
    WINDOW,
    aimed_location,
    located_relief,
    table_depth,
    target_footprint,
    target_window,
)
from inon.features.rgbd import FULL_HEIGHT, FULL_WIDTH, pooled_scans
from inon.predict import Predictor, Scan
from inon.train.loop import Examples, predict_proba, vote
from inon.trials import POOLED_HEIGHT, POOLED_WIDTH, Trial, TrialDataset

BOX_SOURCE = "attention window (the target's footprint in the pre scan)"
HARDEST = 3  # trials per detector and test set


@dataclass(frozen=True)
class DetectorSpec:
    """A detector to test: trained on `trials` (a trial dataset with train, dev and test
    Robot Pairs) or loaded from the model folder `model`; exactly one of the two."""

    name: str
    trials: Path | None = None
    model: Path | None = None

    def __post_init__(self) -> None:
        if (self.trials is None) == (self.model is None):
            raise ExperimentError(
                f"detector {self.name!r}: give a training set or a model folder, not both"
            )


@dataclass(frozen=True)
class SetExamples:
    """One test set's test-fold examples per relation, with each example's trial key."""

    spec: TestSet
    dataset: TrialDataset
    examples: dict[Relation, Examples]
    keys: dict[Relation, list[str]]
    pairs: dict[Relation, list[MatchedPair]]


def _pair_labels(
    dataset: TrialDataset, ctx: ExperimentContext, labels: LabelSource
) -> tuple[Any, Any]:
    robot = (
        relabel_from_trials(dataset, ctx.robot_pairs)
        if labels == "trials"
        else read_on(ctx.robot_pairs, "labelled")
    )
    return robot, trial_labels(dataset) if labels == "trials" else None


def majority_of(relation: Relation, examples: Examples) -> Majority:
    """The test set's own majority class for `relation` (a tie answers yes)."""
    truth = examples.group_labels().float()
    share = float(truth.mean()) if len(truth) else 0.0
    answer: Literal["yes", "no"] = "yes" if share >= 0.5 else "no"
    return Majority(
        relation,
        len(truth),
        len(examples),
        share,
        answer,
        share if answer == "yes" else 1.0 - share,
    )


def fold_examples(
    name: str,
    path: Path,
    kind: SetKind,
    ctx: ExperimentContext,
    labels: LabelSource,
    relations: Sequence[Relation],
    on_trial: Callable[[str], None] | None = None,
    locations: Locations = "found",
    fold: EvalFold = "test",
) -> SetExamples:
    """The `fold` Robot Pairs' trials of a dataset (the test fold: the figures to report; the
    dev fold: what settings are chosen on), as examples (features as training computes them,
    M_att's window as `locations` says), labelled as `labels` says; an error names a set
    without any."""
    dataset = TrialDataset.open(path)
    robot, own = _pair_labels(dataset, ctx, labels)
    matched = {r: match_robot_pairs(dataset, robot, r)[0][fold] for r in relations}
    for relation, found in matched.items():
        if not found:
            raise ExperimentError(
                f"test set {name!r} holds no trial of a {fold}-fold Robot Pair for "
                f"{relation.upper()}",
                path,
            )
    keys = {r: [key for m in found for key in m.keys] for r, found in matched.items()}
    features = load_trial_features(
        dataset, [k for ks in keys.values() for k in ks], on_trial, locations
    )
    examples = {
        r: Examples(*example_arrays(found, features, ctx.embeddings, r, own))
        for r, found in matched.items()
    }
    producer = dataset.producer if isinstance(dataset.producer, dict) else None
    spec = TestSet(
        name,
        str(path),
        kind,
        producer,
        tuple(majority_of(r, examples[r]) for r in relations),
    )
    return SetExamples(spec, dataset, examples, keys, matched)


class Scorer:
    """P(yes) of every example of a test set, one row per seed: (S, N)."""

    detector: Detector

    def probabilities(self, relation: Relation, found: SetExamples) -> np.ndarray:
        raise NotImplementedError


@dataclass
class TrainedScorer(Scorer):
    """Each seed's model at the epoch its training set's dev pairs chose; `dev`: each seed's
    dev pair accuracy at that epoch, `dev_majority`: the dev pairs' majority class (what a
    setting is chosen by; no test set is needed for them)."""

    detector: Detector
    models: dict[Relation, list[torch.nn.Module]]
    zeroed: tuple[str, ...]
    dev: dict[Relation, tuple[float, ...]] = field(default_factory=dict)
    dev_majority: dict[Relation, Majority] = field(default_factory=dict)

    def probabilities(self, relation: Relation, found: SetExamples) -> np.ndarray:
        examples = found.examples[relation].zeroed(self.zeroed)
        return np.stack([predict_proba(model, examples).numpy() for model in self.models[relation]])


def train_detector(
    spec: DetectorSpec,
    ctx: ExperimentContext,
    config: TrainConfig,
    row_label: str,
    labels: LabelSource,
    relations: Sequence[Relation],
    on_epoch: Callable[[int], None] | None = None,
    locations: Locations = "found",
) -> TrainedScorer:
    """`row_label`'s model trained on the training set's train pairs for every seed of
    `config`, each kept at the epoch with the best accuracy on its dev pairs (M_att's window
    on its train and dev trials as `locations` says)."""
    assert spec.trials is not None
    rows = {row.label: row for row in MODEL_ROWS}
    if row_label not in rows:
        raise ExperimentError(f"unknown row {row_label!r}; choose from {', '.join(rows)}")
    row = rows[row_label]
    if row.pretrained:
        raise ExperimentError(f"row {row_label!r} needs All Pairs pretraining; not run here")
    _, prepared = labelled_examples(spec.trials, ctx, labels, relations, locations=locations)
    models: dict[Relation, list[torch.nn.Module]] = {}
    epochs: dict[str, tuple[int, ...]] = {}
    dev: dict[Relation, tuple[float, ...]] = {}
    for relation in relations:
        by_fold = {f: e.zeroed(row.zeroed_inputs) for f, e in prepared.examples[relation].items()}
        model = row_model(row, relation, ctx.embeddings, config, egocentric=True)
        evals = {"dev": by_fold["dev"]}
        runs = model.run(config, by_fold["train"], evals, keep_state_for="dev", on_epoch=on_epoch)
        kept = []
        for seed, history in zip(runs.seeds, runs.histories, strict=True):
            if history.best_state is None:
                raise ExperimentError(f"training {row_label} ({relation.upper()}) kept no state")
            built = model.build(seed)
            built.load_state_dict(history.best_state)
            built.eval()
            kept.append(built)
        models[relation] = kept
        epochs[relation] = tuple(runs.honest_epochs("dev"))
        dev[relation] = tuple(runs.per_seed_honest("dev", "dev"))
    detector = Detector(
        spec.name, "trained", str(spec.trials), row_label, config.seeds, epochs, spec.name
    )
    majority = {r: majority_of(r, prepared.examples[r]["dev"]) for r in relations}
    return TrainedScorer(detector, models, row.zeroed_inputs, dev, majority)


@dataclass
class FolderScorer(Scorer):
    """A saved model folder, answering as `inon predict` does (one 'seed'): given each
    trial's target location (`aimed_location`) when `locations` is "given"; an answer that
    abstains (several candidate targets and no location) is NaN, scored as wrong."""

    detector: Detector
    predictor: Any  # inon.predict.Predictor
    batch: int = 64
    locations: Locations = "found"

    def probabilities(self, relation: Relation, found: SetExamples) -> np.ndarray:

        if relation not in self.predictor.saved.models:
            raise ExperimentError(f"model folder {self.detector.path} has no {relation} model")
        keys = found.keys[relation]
        out: list[float] = []
        for start in range(0, len(keys), self.batch):
            trials = [found.dataset.get(k, pooled=True) for k in keys[start : start + self.batch]]
            aimed = [
                None
                if self.locations == "found" or t.target_location is None
                else aimed_location(t.target_location)
                for t in trials
            ]
            answers = self.predictor.predict_many(
                [Scan(t.pre_rgb, t.pre_depth) for t in trials],
                [Scan(t.post_rgb, t.post_depth) for t in trials],
                [t.grasped for t in trials],
                [t.target for t in trials],
                target_locations=aimed,
            )
            said = [a.p_in if relation == "in" else a.p_on for a in answers]
            out += [float("nan") if p is None else float(p) for p in said]
        return np.asarray(out, np.float64)[None]


def load_detector(
    spec: DetectorSpec, data_root: Path | None = None, locations: Locations = "found"
) -> tuple[FolderScorer, Path | None]:
    """A model folder as a scorer (object names read from `data_root`, default: the installed
    data), and the training set its summary names (None when it names none that is there)."""

    assert spec.model is not None
    predictor = Predictor.load(spec.model, root=data_root)
    meta = predictor.saved.metadata
    trained_on = meta.get("dataset")
    dataset = Path(trained_on) if isinstance(trained_on, str) else None
    if dataset is not None and not (dataset / "index.json").exists():
        dataset = None
    epochs: dict[str, tuple[int, ...]] = {
        r: (int(info["best_epoch"]),)
        for r, info in (meta.get("relations") or {}).items()
        if r in RELATIONS and isinstance(info, dict) and isinstance(info.get("best_epoch"), int)
    }
    seed = meta.get("seed")
    detector = Detector(
        spec.name,
        "model folder",
        str(spec.model),
        str(meta.get("row", "")),
        (int(seed),) if isinstance(seed, int) else (),
        epochs,
        spec.name if dataset is not None else None,
    )
    return FolderScorer(detector, predictor, locations=locations), dataset


def attention_box(trial: Trial, locations: Locations = "found") -> tuple[int, int, int, int]:
    """The window M_att looks at (`inon.features.relief`): WINDOW x WINDOW cells of the
    64x48 grid centred on the target's footprint in the pre scan (with "given" `locations`:
    on the candidate at the trial's target location), as x0, y0, x1, y1 in the full-size
    (640x480) image's pixels."""
    if locations == "given" and trial.target_location is not None:
        scans = (trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth)
        _, looked = located_relief(*scans, location=aimed_location(trial.target_location))
        sx, sy = FULL_WIDTH // POOLED_WIDTH, FULL_HEIGHT // POOLED_HEIGHT
        u0, v0, u1, v1 = looked.box
        return (u0 * sx, v0 * sy, u1 * sx, v1 * sy)
    _, _, pre_depth, _ = pooled_scans(
        trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth
    )
    pre = np.asarray(pre_depth, np.float32)[None]
    footprint = target_footprint((table_depth(pre) - pre) > OUTLINE_MIN_HEIGHT_M)[0]
    rows, cols = target_window(footprint, WINDOW)
    sx, sy = FULL_WIDTH // POOLED_WIDTH, FULL_HEIGHT // POOLED_HEIGHT
    assert rows.start is not None and cols.start is not None
    return (cols.start * sx, rows.start * sy, cols.stop * sx, rows.stop * sy)


def score_cell(
    name: str, found: SetExamples, relation: Relation, probabilities: np.ndarray
) -> Cell:
    """Pair and trial accuracy of (S, N) probabilities against the set's labels."""
    examples = found.examples[relation]
    truth = examples.group_labels()
    per_seed = []
    trial_acc = []
    for p in probabilities:
        # an abstention (NaN) is scored as the wrong answer
        yes = np.where(np.isnan(p), 1 - examples.labels.numpy(), p > 0.5)
        said = torch.from_numpy(yes.astype(np.int64))
        per_seed.append(float((vote(said, examples.groups) == truth).float().mean()))
        trial_acc.append(float((said == examples.labels).float().mean()))
    return Cell(
        name,
        found.spec.name,
        relation,
        float(np.mean(per_seed)),
        float(np.std(per_seed)),
        tuple(per_seed),
        float(np.mean(trial_acc)),
    )


def hardest_trials(
    name: str,
    found: SetExamples,
    probabilities: dict[Relation, np.ndarray],
    count: int = HARDEST,
    locations: Locations = "found",
) -> list[HardTrial]:
    """The `count` trials (over the relations) whose label got the lowest P averaged over
    seeds; ties by key, so the choice is repeatable."""
    scored = []
    for relation, p in probabilities.items():
        mean = p.mean(axis=0)
        labels = found.examples[relation].labels.numpy()
        # an abstention (NaN) is as wrong as an answer gets, and shows P(yes) 0.5
        right = np.nan_to_num(np.where(labels == 1, mean, 1.0 - mean), nan=0.0)
        mean = np.nan_to_num(mean, nan=0.5)
        for key, label, yes, sure in zip(found.keys[relation], labels, mean, right, strict=True):
            scored.append((float(sure), key, relation, int(label), float(yes)))
    scored.sort(key=lambda item: (item[0], item[1], item[2]))
    out = []
    for _, key, relation, label, yes in scored[:count]:
        trial = found.dataset.get(key, pooled=True)
        out.append(
            HardTrial(
                name,
                found.spec.name,
                relation,
                key,
                trial.grasped,
                trial.target,
                label,
                yes,
                attention_box(trial, locations),
                BOX_SOURCE,
            )
        )
    return out


def run_robustness(
    detectors: Sequence[DetectorSpec],
    shifts: Sequence[tuple[str, Path]],
    *,
    ctx: ExperimentContext,
    config: TrainConfig | None = None,
    row_label: str = "Ego att",
    labels: LabelSource = "trials",
    relations: Sequence[Relation] = RELATIONS,
    hardest: int = HARDEST,
    on_step: Callable[[str], None] | None = None,
    data_root: Path | None = None,
    evaluations: Sequence[tuple[str, Path]] = (),
    locations: Locations = "found",
    fold: EvalFold = "test",
) -> RobustnessResults:
    """Every detector on every test set: the in-domain sets (each detector's training set's
    test fold), the `evaluations` (name, trial dataset: other sets of the training domains)
    and the held-out `shifts` (name, trial dataset). `data_root`: the paper's data
    a model folder's object names are read from (default: the installed copy). `locations`:
    where M_att's window goes on every trial, trained and tested alike: "found" in the pre
    scan, or "given" at each trial's recorded target location (`aimed_location`). `fold`: the
    Robot Pairs scored in every set: "test" (the figures to report) or "dev" (to choose a
    setting on, with shifted sets made for the dev pairs; the in-domain figure is then the dev
    fold each seed's epoch was chosen on)."""
    config = config or TrainConfig()
    if not detectors:
        raise ExperimentError("name at least one detector (a training set or a model folder)")
    names = [d.name for d in detectors]
    shift_names = [name for name, _ in (*evaluations, *shifts)]
    if len(set(names)) != len(names) or len(set(shift_names)) != len(shift_names):
        raise ExperimentError("each detector and each shifted set needs a name of its own")
    if set(names) & set(shift_names):
        raise ExperimentError(
            "a shifted set may not take a detector's name (that names its in-domain set)"
        )
    step = on_step or (lambda _: None)
    scorers: list[Scorer] = []
    in_domain: list[tuple[str, Path]] = []
    for spec in detectors:
        if spec.trials is not None:
            scorers.append(
                train_detector(spec, ctx, config, row_label, labels, relations, locations=locations)
            )
            in_domain.append((spec.name, spec.trials))
        else:
            folder, trained_on = load_detector(spec, data_root, locations)
            scorers.append(folder)
            if trained_on is not None:
                in_domain.append((spec.name, trained_on))
        step(f"detector {spec.name}")
    sets: list[SetExamples] = []
    seen: dict[str, str] = {}
    for name, path in in_domain:
        resolved = str(Path(path).resolve())
        if resolved in seen:  # two detectors trained on one set share its in-domain figures
            continue
        seen[resolved] = name
        sets.append(
            fold_examples(
                name,
                Path(path),
                "in-domain",
                ctx,
                labels,
                relations,
                locations=locations,
                fold=fold,
            )
        )
    kinds: tuple[tuple[SetKind, Sequence[tuple[str, Path]]], ...] = (
        ("evaluation", evaluations),
        ("shift", shifts),
    )
    for kind, named in kinds:
        for name, path in named:
            sets.append(
                fold_examples(
                    name, Path(path), kind, ctx, labels, relations, locations=locations, fold=fold
                )
            )
            step(f"test set {name}")
    scorers = [_pointed_at(s, seen, in_domain) for s in scorers]
    cells: list[Cell] = []
    hard: list[HardTrial] = []
    for scorer in scorers:
        name = scorer.detector.name
        for found in sets:
            p = {r: scorer.probabilities(r, found) for r in relations}
            cells += [score_cell(name, found, r, p[r]) for r in relations]
            if found.spec.kind != "in-domain" and hardest > 0:
                hard += hardest_trials(name, found, p, hardest, locations)
        step(f"scored {name}")
    meta = ctx.metadata() | {
        "train_config": replace(config).as_dict(),
        "row": row_label,
        "labels": labels,
        "locations": locations,
        "folds_tested": fold,
        "protocol": "honest: each seed's weights from the epoch with the best dev accuracy of "
        f"its own training set; only {fold}-fold Robot Pairs are tested",
        "accuracy": "pairs: each pair's answer the majority vote of its trials' answers",
    }
    return RobustnessResults(
        meta,
        tuple(f.spec for f in sets),
        tuple(s.detector for s in scorers),
        tuple(cells),
        tuple(hard),
    )


def _pointed_at(scorer: Scorer, seen: dict[str, str], in_domain: list[tuple[str, Path]]) -> Scorer:
    """A detector whose training set is another's names that set as its in-domain one."""
    own = dict(in_domain).get(scorer.detector.name)
    if own is None:
        return scorer
    scorer.detector = replace(scorer.detector, in_domain=seen[str(Path(own).resolve())])
    return scorer


def _fmt(cell: Cell | None) -> str:
    if cell is None:
        return "—"
    return f"{cell.mean:.3f} ± {cell.std:.3f}"


def gap(results: RobustnessResults, detector: Detector, cell: Cell) -> float | None:
    """A shifted cell's accuracy minus the detector's own in-domain figure."""
    if detector.in_domain is None:
        return None
    own = results.cell(detector.name, detector.in_domain, cell.relation)
    return None if own is None else cell.mean - own.mean


def render_markdown(results: RobustnessResults) -> str:
    """The table: one row per test set and relation, the set's majority class beside each
    detector's pair accuracy (mean ± std over seeds) and, on a shift, its gap to the
    detector's own in-domain figure."""
    header = ["test set", "kind", "rel.", "pairs", "trials", "majority class"]
    for d in results.detectors:
        header += [f"{d.name}", f"{d.name} Δ in-domain"]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
    ]
    for test_set, relation, majority in results.table_rows():
        row = [
            test_set.name,
            test_set.kind,
            relation.upper(),
            "—" if majority is None else str(majority.pairs),
            "—" if majority is None else str(majority.trials),
            majority_text(majority),
        ]
        for d in results.detectors:
            cell = results.cell(d.name, test_set.name, relation)
            delta = None if cell is None else gap(results, d, cell)
            row += [
                _fmt(cell),
                "—" if delta is None or test_set.name == d.in_domain else f"{delta:+.3f}",
            ]
        lines.append("| " + " | ".join(row) + " |")
    seeds = {d.name: len(d.seeds) for d in results.detectors}
    fold = str(results.meta.get("folds_tested", "test"))
    notes = [
        "",
        f"{fold.capitalize()}-fold Robot Pairs only; pair accuracy (each pair's answer the "
        "majority vote of its trials'), mean ± std over seeds "
        + ", ".join(f"{name}: {n}" for name, n in seeds.items())
        + "; each seed's epoch chosen on its own training set's dev pairs. Majority class: "
        "always giving the test set's own more common answer.",
    ]
    if results.hardest:
        notes += ["", "Hardest shifted trials (lowest P of the true answer, mean over seeds):", ""]
        notes += [
            f"- {h.detector} on {h.test_set}, {h.relation.upper()}: {h.grasped} → {h.target} "
            f"(trial {h.key}), truth {'yes' if h.label else 'no'}, P(yes) {h.p_yes:.2f}, "
            f"looked at x {h.box[0]}–{h.box[2]}, y {h.box[1]}–{h.box[3]}"
            for h in results.hardest
        ]
    return "\n".join(lines + notes) + "\n"
