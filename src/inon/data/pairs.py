"""Labelled object pairs: All Pairs (crowd judgements), Robot Pairs (robot outcomes), and the
three people's own judgements of the dev/test pairs.

Labels are 1 = yes, 0 = no. Both the crowd's "maybe" (annotators disagreed) and the robot's
"M" (mixed outcomes over the five trials) round to no, as in the paper, unless asked to keep
three classes (0 no, 1 maybe, 2 yes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS
from inon.data._files import read_csv_rows, read_json
from inon.data.cache import default_data_root
from inon.data.errors import DataError
from inon.data.objects import SPLIT_FILE, load_objects
from inon.objects import ObjectTable, UnknownObjectError

# 065-f_cups is nearly identical to 065-e_cups of the test fold: the paper trains without it.
PAPER_TRAIN_EXCLUDED = ("065-f_cups",)
TRIALS_PER_PAIR = 5


@dataclass(frozen=True)
class LabelledPair:
    grasped: str
    target: str
    label: int  # 0/1, or 0/1/2 when three classes are kept


@dataclass(frozen=True)
class AllPairs:
    """Crowd labels per fold and relation: `pairs[fold][relation]` is a list of LabelledPair."""

    pairs: dict[str, dict[str, list[LabelledPair]]]
    three_class: bool
    excluded: tuple[str, ...]
    n_excluded: dict[str, dict[str, int]]

    def get(self, fold: str, relation: str) -> list[LabelledPair]:
        if fold not in self.pairs or relation not in RELATIONS:
            raise DataError(f"no All Pairs for fold {fold!r} and relation {relation!r}")
        return self.pairs[fold][relation]


def round_three_class(label: int, three_class: bool) -> int:
    """0 no / 1 maybe / 2 yes -> 0/1 with maybe as no (the paper), or unchanged."""
    return label if three_class else int(label == 2)


def load_all_pairs(
    root: str | Path | None = None,
    *,
    three_class: bool = False,
    exclude_from_train: tuple[str, ...] = PAPER_TRAIN_EXCLUDED,
) -> AllPairs:
    root = Path(root) if root is not None else default_data_root()
    path = root / SPLIT_FILE
    split = read_json(path)
    out: dict[str, dict[str, list[LabelledPair]]] = {}
    n_excluded: dict[str, dict[str, int]] = {}
    try:
        names = [str(n) for n in split["names"]]
        for fold in FOLDS:
            out[fold], n_excluded[fold] = {}, {}
            for relation in RELATIONS:
                block = split["folds"][fold][relation]
                ob1, ob2, labels = block["ob1"], block["ob2"], block["label"]
                if not len(ob1) == len(ob2) == len(labels):
                    raise DataError(f"folds.{fold}.{relation}: ob1/ob2/label lengths differ", path)
                kept, dropped = [], 0
                for a, b, label in zip(ob1, ob2, labels, strict=True):
                    if int(label) not in (0, 1, 2):
                        raise DataError(
                            f"folds.{fold}.{relation}: label {label!r} not in 0/1/2", path
                        )
                    grasped, target = names[int(a)], names[int(b)]
                    if fold == "train" and (
                        grasped in exclude_from_train or target in exclude_from_train
                    ):
                        dropped += 1
                        continue
                    kept.append(
                        LabelledPair(grasped, target, round_three_class(int(label), three_class))
                    )
                out[fold][relation], n_excluded[fold][relation] = kept, dropped
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise DataError(f"unexpected structure: {exc!r}", path) from exc
    return AllPairs(out, three_class, tuple(exclude_from_train), n_excluded)


@dataclass(frozen=True)
class RobotPair:
    grasped: str
    target: str
    fold: str
    label_in: int | None  # None when the target is not a container: not an IN pair
    label_on: int
    raw_in: str  # the file's own value: y / n / m
    raw_on: str

    def label(self, relation: str) -> int | None:
        return self.label_in if relation == "in" else self.label_on


@dataclass(frozen=True)
class SkippedRow:
    path: Path
    line: int
    pair: str
    reason: str
    kind: str  # not-run, partial, note (free text instead of a trial count), excluded


@dataclass
class RobotPairs:
    pairs: list[RobotPair]
    skipped: list[SkippedRow] = field(default_factory=list)
    keep_maybe: bool = False
    # Which reading of the ON labels these are (`inon.data.readings`): "labelled" as loaded.
    on_reading: str = "labelled"

    def get(self, fold: str, relation: str) -> list[RobotPair]:
        """The pairs of `fold` that count for `relation` (IN needs a container target)."""
        return [p for p in self.pairs if p.fold == fold and p.label(relation) is not None]


_ROBOT_LABELS = {"y": 2, "n": 0, "m": 1}


def _robot_label(value: str, keep_maybe: bool, path: Path, line: int, column: str) -> int:
    code = _ROBOT_LABELS.get(value.strip().lower())
    if code is None:
        raise DataError(f"line {line}: column {column!r} is {value!r}, expected Y, N or M", path)
    return round_three_class(code, keep_maybe)


def load_robot_pairs(
    root: str | Path | None = None,
    *,
    keep_maybe: bool = False,
    objects: ObjectTable | None = None,
    exclude_from_train: tuple[str, ...] = PAPER_TRAIN_EXCLUDED,
) -> RobotPairs:
    """Robot Pairs from `src/robo_exec_gt/{fold}.labels.csv`, read by column name.

    Rows without exactly five trials (not run, or run partially) are left out and listed in
    `skipped` with the reason; so are train pairs with an excluded object (as All Pairs).
    """
    root = Path(root) if root is not None else default_data_root()
    objects = objects or load_objects(root)
    result = RobotPairs([], [], keep_maybe)
    for fold in FOLDS:
        path = root / "src" / "robo_exec_gt" / f"{fold}.labels.csv"
        _, rows = read_csv_rows(path, columns=["Pair", "Num Trials", "GT in", "GT on"])
        for line, row in rows:
            pair_text = row.get("Pair", "")
            if not pair_text:
                continue  # blank separator rows
            parts = [p.strip() for p in pair_text.split("+")]
            if len(parts) != 2 or not all(parts):
                raise DataError(f"line {line}: pair {pair_text!r} is not 'GRASPED + TARGET'", path)
            try:
                grasped, target = (objects.resolve(p) for p in parts)
            except UnknownObjectError as exc:
                raise UnknownObjectError(exc.name, objects.names, path) from None
            trials = row.get("Num Trials", "")
            if trials != str(TRIALS_PER_PAIR):
                if not trials:
                    kind = "not-run"
                elif trials.isdigit():
                    kind = "partial"
                else:
                    kind = "note"
                reason = "not run" if not trials else f"Num Trials is {trials!r}, not 5"
                result.skipped.append(SkippedRow(path, line, pair_text, reason, kind))
                continue
            if fold == "train" and {grasped.name, target.name} & set(exclude_from_train):
                result.skipped.append(
                    SkippedRow(
                        path,
                        line,
                        pair_text,
                        "excluded from training (near-duplicate of a test object)",
                        "excluded",
                    )
                )
                continue
            if grasped.fold != fold or target.fold != fold:
                raise DataError(f"line {line}: pair {pair_text!r} mixes folds", path)
            raw_in, raw_on = row.get("GT in", ""), row.get("GT on", "")
            label_on = _robot_label(raw_on, keep_maybe, path, line, "GT on")
            label_in = (
                _robot_label(raw_in, keep_maybe, path, line, "GT in")
                if target.is_container
                else None
            )
            result.pairs.append(
                RobotPair(
                    grasped.name,
                    target.name,
                    fold,
                    label_in,
                    label_on,
                    raw_in.strip().lower(),
                    raw_on.strip().lower(),
                )
            )
    return result


@dataclass(frozen=True)
class HumanJudgement:
    annotator: int
    fold: str
    grasped: str
    target: str
    answer: str  # in / on / no / same
    has_in_rgbd: bool
    has_on_rgbd: bool


def load_human_judgements(
    root: str | Path | None = None, *, objects: ObjectTable | None = None
) -> list[HumanJudgement]:
    """Three people's judgements, `src/human_exec_gt/{0,1,2}.{dev,test}.csv`; blanks skipped."""
    root = Path(root) if root is not None else default_data_root()
    objects = objects or load_objects(root)
    out = []
    for annotator in (0, 1, 2):
        for fold in EVAL_FOLDS:
            path = root / "src" / "human_exec_gt" / f"{annotator}.{fold}.csv"
            answer_column = f"A{annotator}"  # each person's file names the answer after them
            _, rows = read_csv_rows(  # some rows carry a trailing note
                path,
                extra_fields=True,
                columns=["X", "Y", "has_in_rgbd", "has_on_rgbd", answer_column],
            )
            for line, row in rows:
                if not row.get("X"):
                    continue
                answer = row[answer_column].strip().lower()
                if answer in ("", "-"):
                    continue  # the person left this pair unanswered
                if answer not in ("in", "on", "no", "same"):
                    raise DataError(
                        f"line {line}: answer {row[answer_column]!r} not in in/on/no/same", path
                    )
                try:
                    grasped, target = objects.resolve(row["X"]), objects.resolve(row["Y"])
                except UnknownObjectError as exc:
                    raise UnknownObjectError(exc.name, objects.names, path) from None
                flags = []
                for column in ("has_in_rgbd", "has_on_rgbd"):
                    value = row[column].strip().upper()
                    if value not in ("TRUE", "FALSE"):
                        raise DataError(
                            f"line {line}: {column} is {row[column]!r}, not TRUE/FALSE", path
                        )
                    flags.append(value == "TRUE")
                out.append(
                    HumanJudgement(annotator, fold, grasped.name, target.name, answer, *flags)
                )
    return out
