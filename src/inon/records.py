"""Typed results: the records the experiments write and the report and `inon predict` read.

A results file (`inon.experiments.engine.results_writer.write_results`, read back by
`inon.report.results_reader`) holds one `Record` per (table, fold, row, relation): the accuracy
under the paper's protocol and the honest one (`Stats`), the paper's figure, and what only some
rows carry (the pairs and each seed's predictions, the reading of the robot's ON labels, and
row-specific details: train accuracy, curves, the physics rule, the people who answered). An
experiment's whole output is a `ResultsDocument` (name, meta, records; the egocentric
experiment's meta holds its `FoldCoverage`). A calibrated model's summary is a `Calibration`
(temperature, calibration error, `Abstention` per confidence threshold); what `inon experiment
train-model` saves is a `PredictorSummary` (per relation a `KeptModel`: its `KeptEpoch` and
calibration; the `PriorSummary` beside). The sim-to-real learning curve's results are in
`inon.experiments.studies.learning_curve_records`, built on the checks here.

Results stay typed from where they are built to the writer, the one place they turn into
JSON; a reader checks them back with `from_json`.

Each class turns into the JSON the files hold (`to_json`, key for key and in the order the
writers wrote before these types, so the files are the same and older ones still read) and
back (`from_json`, where a reader needs it, which checks the value and names what is wrong
in a `RecordError`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NotRequired, TypedDict, cast

from inon.choices import EVAL_FOLDS, RELATIONS, EvalFold, Fold, Relation


class StatsJSON(TypedDict):
    mean: float
    std: float
    per_seed: NotRequired[list[float]]
    epochs: NotRequired[list[int]]


class AbstentionJSON(TypedDict):
    threshold: float
    coverage: float
    accuracy: float | None


class CalibrationJSON(TypedDict):
    temperature: float
    fitted_on: str | None
    ece_dev_before: NotRequired[float]
    ece_dev_after: NotRequired[float]
    ece_test_before: NotRequired[float]
    ece_test_after: NotRequired[float]
    abstention_test: NotRequired[list[AbstentionJSON]]
    note: NotRequired[str]


class FoldCoverageJSON(TypedDict):
    relation: Relation
    fold: Fold
    expected: int
    found: int
    trials: int
    missing: list[str]


class KeptModelJSON(TypedDict):
    best_epoch: int
    dev_accuracy: float
    test_accuracy: float
    coverage: NotRequired[list[FoldCoverageJSON]]
    train_pairs: NotRequired[int]
    calibration: CalibrationJSON


class KeptModelsJSON(TypedDict):
    """What every saved set of per-relation models records: the row and seed that trained
    them, each relation's model and the fitted temperatures."""

    row: str
    seed: int
    temperature: dict[str, float]
    relations: dict[str, KeptModelJSON]


class PriorSummaryJSON(KeptModelsJSON):
    trained_on: str


class TrainConfigJSON(TypedDict):
    """The training settings as results files and training summaries record them."""

    seeds: list[int]
    epochs: int
    batch_size: int
    lr: float
    object_lr_on: float
    augmentation: NotRequired[str]  # only when on
    balance_classes: NotRequired[bool]  # only when on


class PredictorSummaryJSON(KeptModelsJSON):
    labels: str
    on_reading: str | None
    train_config: TrainConfigJSON
    dataset: str
    training: NotRequired[dict[str, TrainConfigJSON]]
    joint_with: NotRequired[dict[str, object]]
    locations: NotRequired[str]
    finetune: NotRequired[dict[str, object]]
    prior: NotRequired[PriorSummaryJSON]


class ResultsDocumentJSON(TypedDict):
    experiment: str
    meta: dict[str, object]
    # A record's fixed fields, then what only its row carries (`Record.details`).
    records: list[dict[str, object]]


class RecordError(ValueError):
    """A results value that is not what its type says (the message names where)."""


def is_number(value: Any) -> bool:
    """A JSON number (not a boolean)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def checked_object(value: Any, where: str) -> dict[str, Any]:
    """`value` when it is a JSON object; a RecordError naming `where` otherwise."""
    if not isinstance(value, dict):
        raise RecordError(f"{where} is not an object")
    return value


@dataclass(frozen=True)
class Stats:
    """Accuracy over seeds: mean and standard deviation, and (when kept) each seed's figure
    and, for the honest test figure, the epoch dev chose for each seed."""

    mean: float
    std: float
    per_seed: tuple[float, ...] | None = None
    epochs: tuple[int, ...] | None = None

    @classmethod
    def single(cls, accuracy: float) -> Stats:
        """One figure with no seeds to vary (a rule, people's answers)."""
        return cls(accuracy, 0.0, (accuracy,))

    def to_json(self) -> StatsJSON:
        out = StatsJSON(mean=self.mean, std=self.std)
        if self.per_seed is not None:
            out["per_seed"] = list(self.per_seed)
        if self.epochs is not None:
            out["epochs"] = list(self.epochs)
        return out

    @classmethod
    def from_json(cls, value: Any, where: str) -> Stats:
        if not isinstance(value, dict) or not is_number(value.get("mean")):
            raise RecordError(f"{where}: expected {{'mean': number, 'std': number, ...}}")
        if not is_number(value.get("std")):
            raise RecordError(f"{where}: expected {{'mean': number, 'std': number, ...}}")
        per_seed, epochs = value.get("per_seed"), value.get("epochs")
        return cls(
            float(value["mean"]),
            float(value["std"]),
            None if per_seed is None else tuple(per_seed),
            None if epochs is None else tuple(epochs),
        )


Pair = tuple[str, str, int]  # grasped, target, label


@dataclass(frozen=True)
class Record:
    """One cell of a table: a row's accuracy on one fold for one relation."""

    table: str
    fold: EvalFold
    row: str
    relation: Relation
    paper_protocol: Stats
    honest: Stats | None = None
    paper: tuple[float, float] | None = None  # the paper's (mean, std), when it reports one
    # With `pairs` (in the order the predictions follow): each seed's prediction per pair at
    # its dev-chosen epoch (for confusion matrices and per-pair comparisons).
    pairs: tuple[Pair, ...] | None = None
    predictions: tuple[tuple[int, ...], ...] | None = None
    on_reading: str | None = None  # how the robot's ON labels were read ("both" for IN)
    details: Mapping[str, Any] = field(default_factory=dict)  # what only this row carries

    def to_json(self) -> dict[str, object]:
        """The record's fixed fields, then its details (any JSON: a row's own)."""
        out: dict[str, object] = {
            "table": self.table,
            "fold": self.fold,
            "row": self.row,
            "relation": self.relation,
            "paper_protocol": self.paper_protocol.to_json(),
            "paper": self.paper,
        }
        if self.honest is not None:
            out["honest"] = self.honest.to_json()
        if self.pairs is not None:
            out["pairs"] = [list(p) for p in self.pairs]
        if self.predictions is not None:
            out["predictions"] = [list(p) for p in self.predictions]
        out |= self.details
        # Last, as in every file written so far (the reading used to be added to the written
        # dict after its details): the files stay byte for byte the same.
        if self.on_reading is not None:
            out["on_reading"] = self.on_reading
        return out

    @classmethod
    def from_json(cls, value: Any, index: int) -> Record:
        """Record `index` of a results file, checked."""
        where = f"record {index}"
        value = checked_object(value, where)
        for key in ("table", "fold", "row", "relation", "paper_protocol"):
            if key not in value:
                raise RecordError(f"{where} has no {key!r}")
        if value["fold"] not in EVAL_FOLDS:
            raise RecordError(f"{where}: fold {value['fold']!r} is not one of {EVAL_FOLDS}")
        if value["relation"] not in RELATIONS:
            raise RecordError(f"{where}: relation {value['relation']!r} is not one of {RELATIONS}")
        where = f"{where} ({value['fold']} {value['row']} {value['relation']})"
        paper_protocol = Stats.from_json(value["paper_protocol"], f"{where} paper_protocol")
        honest = None
        if "honest" in value:
            honest = Stats.from_json(value["honest"], f"{where} honest")
        paper = value.get("paper")
        if paper is not None and not (
            isinstance(paper, list | tuple) and len(paper) == 2 and all(map(is_number, paper))
        ):
            raise RecordError(f"{where}: paper must be [mean, std] or null, got {paper!r}")
        pairs, predictions = _pairs_and_predictions(value, where)
        known = {*cls.__dataclass_fields__} - {"details"}
        return cls(
            table=str(value["table"]),
            fold=cast(EvalFold, value["fold"]),
            row=str(value["row"]),
            relation=cast(Relation, value["relation"]),
            paper_protocol=paper_protocol,
            honest=honest,
            paper=None if paper is None else (float(paper[0]), float(paper[1])),
            pairs=pairs,
            predictions=predictions,
            on_reading=value.get("on_reading"),
            details={k: v for k, v in value.items() if k not in known},
        )


def _pairs_and_predictions(
    value: dict[str, Any], where: str
) -> tuple[tuple[Pair, ...] | None, tuple[tuple[int, ...], ...] | None]:
    pairs = value.get("pairs")
    if "predictions" not in value:
        return (None if pairs is None else tuple(tuple(p) for p in pairs)), None
    if not isinstance(pairs, list) or not all(isinstance(p, list) and len(p) == 3 for p in pairs):
        raise RecordError(f"{where}: predictions without [grasped, target, label] pairs")
    predictions = value["predictions"]
    for seed, predicted in enumerate(predictions):
        if not isinstance(predicted, list) or len(predicted) != len(pairs):
            raise RecordError(
                f"{where}: seed {seed} has {len(predicted)} predictions for {len(pairs)} pairs"
            )
    return (
        tuple((str(g), str(t), int(label)) for g, t, label in pairs),
        tuple(tuple(int(x) for x in p) for p in predictions),
    )


def records_to_json(records: Sequence[Record]) -> list[dict[str, object]]:
    return [record.to_json() for record in records]


def records_from_json(values: Sequence[Any]) -> tuple[Record, ...]:
    """The records of a results file's "records" list, each checked (`Record.from_json`)."""
    return tuple(Record.from_json(value, index) for index, value in enumerate(values))


def _meta_json(value: Any) -> Any:
    """A meta value as JSON: a typed value (with `to_json`, e.g. `FoldCoverage`) or a tuple
    of them turned into JSON; any other value is JSON already."""
    if isinstance(value, tuple):
        return [_meta_json(item) for item in value]
    to_json = getattr(value, "to_json", None)
    return to_json() if callable(to_json) else value


@dataclass(frozen=True)
class ResultsDocument:
    """What a results file holds: the experiment's name, its meta (settings, provenance: JSON
    as it is, except typed values such as the egocentric experiment's coverage, a tuple of
    `FoldCoverage`) and its records. An experiment returns one; only its writer turns it into
    JSON (`to_json`)."""

    experiment: str
    meta: dict[str, Any]
    records: tuple[Record, ...]

    def to_json(self) -> ResultsDocumentJSON:
        return ResultsDocumentJSON(
            experiment=self.experiment,
            meta={key: _meta_json(value) for key, value in self.meta.items()},
            records=records_to_json(self.records),
        )


@dataclass(frozen=True)
class Abstention:
    """Answering only when the predicted class's probability is at least `threshold`."""

    threshold: float
    coverage: float  # share of examples answered
    accuracy: float | None  # accuracy on the answered ones (None when none is answered)

    @classmethod
    def from_json(cls, value: Any, where: str) -> Abstention:
        if not isinstance(value, dict) or not all(
            is_number(value.get(k)) for k in ("threshold", "coverage")
        ):
            raise RecordError(f"{where}: expected {{'threshold', 'coverage', 'accuracy'}}")
        accuracy = value.get("accuracy")
        return cls(
            float(value["threshold"]),
            float(value["coverage"]),
            None if accuracy is None else float(accuracy),
        )


@dataclass(frozen=True)
class Calibration:
    """Temperature scaling of one model: T, what it was fitted on (None: not fitted), the
    test examples' expected calibration error before and after, and per confidence
    threshold the test coverage and accuracy; `note` says why a model was left uncalibrated."""

    temperature: float
    fitted_on: str | None
    ece_test_before: float | None = None
    ece_test_after: float | None = None
    abstention_test: tuple[Abstention, ...] | None = None
    note: str | None = None
    # The dev examples' ECE without and with the fitted T: what decides whether T is applied.
    ece_dev_before: float | None = None
    ece_dev_after: float | None = None

    def to_json(self) -> CalibrationJSON:
        out = CalibrationJSON(temperature=self.temperature, fitted_on=self.fitted_on)
        if self.ece_dev_before is not None:
            out["ece_dev_before"] = self.ece_dev_before
        if self.ece_dev_after is not None:
            out["ece_dev_after"] = self.ece_dev_after
        if self.ece_test_before is not None:
            out["ece_test_before"] = self.ece_test_before
        if self.ece_test_after is not None:
            out["ece_test_after"] = self.ece_test_after
        if self.abstention_test is not None:
            out["abstention_test"] = [
                AbstentionJSON(threshold=a.threshold, coverage=a.coverage, accuracy=a.accuracy)
                for a in self.abstention_test
            ]
        if self.note is not None:
            out["note"] = self.note
        return out

    @classmethod
    def from_json(cls, value: Any, where: str = "calibration") -> Calibration:
        if not isinstance(value, dict) or not is_number(value.get("temperature")):
            raise RecordError(f"{where}: expected {{'temperature': number, ...}}")
        table = value.get("abstention_test")
        if table is not None and not isinstance(table, list):
            raise RecordError(f"{where}: abstention_test is not a list")
        before, after = value.get("ece_test_before"), value.get("ece_test_after")
        dev_before, dev_after = value.get("ece_dev_before"), value.get("ece_dev_after")
        return cls(
            temperature=float(value["temperature"]),
            fitted_on=value.get("fitted_on"),
            ece_test_before=None if before is None else float(before),
            ece_test_after=None if after is None else float(after),
            abstention_test=None
            if table is None
            else tuple(Abstention.from_json(a, f"{where} abstention_test") for a in table),
            note=value.get("note"),
            ece_dev_before=None if dev_before is None else float(dev_before),
            ece_dev_after=None if dev_after is None else float(dev_after),
        )

    def abstention_at(self, min_confidence: float) -> Abstention | None:
        """The measured setting at the highest threshold not above `min_confidence`."""
        below = [a for a in self.abstention_test or () if a.threshold <= min_confidence + 1e-9]
        return below[-1] if below else None


@dataclass(frozen=True)
class FoldCoverage:
    """How much of one fold's Robot Pairs (for one relation) a trial dataset holds."""

    relation: Relation
    fold: Fold
    expected: int  # Robot Pairs of this fold and relation
    found: int  # of them, pairs with at least one trial in the dataset
    trials: int  # trials of the found pairs
    missing: tuple[str, ...]  # "grasped + target" of the pairs with no trial

    def to_json(self) -> FoldCoverageJSON:
        return cast(FoldCoverageJSON, asdict(self) | {"missing": list(self.missing)})

    @classmethod
    def from_json(cls, value: Any, where: str) -> FoldCoverage:
        value = checked_object(value, where)
        if value.get("relation") not in RELATIONS or not isinstance(value.get("fold"), str):
            raise RecordError(f"{where}: expected a relation and a fold")
        for key in ("expected", "found", "trials"):
            if not isinstance(value.get(key), int):
                raise RecordError(f"{where}: {key} is not a count")
        missing = value.get("missing", [])
        if not isinstance(missing, list):
            raise RecordError(f"{where}: missing is not a list of pairs")
        return cls(
            cast(Relation, value["relation"]),
            cast(Fold, value["fold"]),
            int(value["expected"]),
            int(value["found"]),
            int(value["trials"]),
            tuple(str(m) for m in missing),
        )


@dataclass(frozen=True)
class KeptEpoch:
    """A trained seed kept at the epoch with the best dev accuracy: that epoch, and its dev
    and test accuracy."""

    best_epoch: int
    dev_accuracy: float
    test_accuracy: float


@dataclass(frozen=True)
class KeptModel:
    """One relation's model as saved for `inon predict`: its kept epoch and calibration; for
    an egocentric model the dataset's coverage of each fold, for the object-data prior the
    number of train pairs."""

    kept: KeptEpoch
    calibration: Calibration
    coverage: tuple[FoldCoverage, ...] | None = None
    train_pairs: int | None = None

    def to_json(self) -> KeptModelJSON:
        # In the order every file written holds them: the calibration last.
        out: dict[str, object] = asdict(self.kept)
        if self.coverage is not None:
            out["coverage"] = [c.to_json() for c in self.coverage]
        if self.train_pairs is not None:
            out["train_pairs"] = self.train_pairs
        out["calibration"] = self.calibration.to_json()
        return cast(KeptModelJSON, out)


@dataclass(frozen=True)
class PriorSummary:
    """The object-data prior saved beside a predictor's models
    (`inon.experiments.training.object_prior`)."""

    row: str
    seed: int
    trained_on: str
    relations: Mapping[str, KeptModel]

    @property
    def temperature(self) -> dict[str, float]:
        return {r: m.calibration.temperature for r, m in self.relations.items()}

    def to_json(self) -> PriorSummaryJSON:
        return PriorSummaryJSON(
            row=self.row,
            seed=self.seed,
            trained_on=self.trained_on,
            temperature=self.temperature,
            relations={r: m.to_json() for r, m in self.relations.items()},
        )


@dataclass(frozen=True)
class PredictorSummary:
    """What `inon experiment train-model` saved: the row, its labels and training, each
    relation's kept model, and the object-data prior beside them. The model folder's
    metadata is `to_json(prior=False)`; training_summary.json is `to_json()`."""

    row: str
    labels: str
    on_reading: str | None
    seed: int
    train_config: TrainConfigJSON
    dataset: str
    relations: Mapping[str, KeptModel]
    prior: PriorSummary
    # The second set the models trained on beside the Robot Pairs (`--joint-with`), if any.
    joint_with: Mapping[str, Any] | None = None
    # Where M_att's window went on the trials it trained on: "found" in the pre scan, or
    # "given" at each trial's recorded target location (recorded only then).
    locations: str = "found"
    # The model it was fine-tuned from, with the before and after figures, if any.
    finetune: Mapping[str, Any] | None = None
    # Per relation, the settings its model trained with: the row's own (M_att's batch and
    # rate, its ON's class balancing) over `train_config`, the shared ones.
    training: Mapping[str, TrainConfigJSON] | None = None

    @property
    def temperature(self) -> dict[str, float]:
        """The fitted temperatures: a relation left at T = 1 (`note`) is not calibrated."""
        return {
            r: m.calibration.temperature
            for r, m in self.relations.items()
            if m.calibration.fitted_on is not None
        }

    def to_json(self, prior: bool = True) -> PredictorSummaryJSON:
        out = PredictorSummaryJSON(
            temperature=self.temperature,
            row=self.row,
            labels=self.labels,
            on_reading=self.on_reading,
            seed=self.seed,
            train_config=self.train_config,
            dataset=self.dataset,
            relations={r: m.to_json() for r, m in self.relations.items()},
        )
        if self.training is not None:
            out["training"] = dict(self.training)
        if self.joint_with is not None:
            out["joint_with"] = dict(self.joint_with)
        if self.locations != "found":
            out["locations"] = self.locations
        if self.finetune is not None:
            out["finetune"] = dict(self.finetune)
        if prior:
            out["prior"] = self.prior.to_json()
        return out
