"""Your own trials, your own folds: labels from a CSV, and object-disjoint train/dev/test folds.

`label_trials` sets the IN / ON labels of a dataset's trials from a CSV, per trial
(grasped,target,trial,in,on) or per pair (grasped,target,in,on: every trial of the pair).

`split_objects` makes folds as the paper's are: each object in exactly one fold, each pair
kept in the fold of its two objects (a pair whose objects fall in different folds cannot be
used and is listed as dropped). Of `tries` seeded random partitions of the objects (about
the asked shares of objects per fold), it keeps the one that keeps the most pairs with every
fold holding pairs of each relation; it looks at how many pairs are kept, never at labels.

A folds file is JSON {"format": "inon-folds", "version": 1, "objects": {name: fold},
"pairs": [{"grasped", "target", "fold"}], "dropped": [...], ...}; `robot_pairs_from_folds`
turns it and a labelled dataset into the `RobotPairs` every experiment reads in place of the
paper's (each pair labelled from its trials: yes when every trial says yes, as the paper's).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inon._io import write_json
from inon.choices import FOLDS, RELATIONS
from inon.data.pairs import RobotPair, RobotPairs
from inon.trials.dataset import TrialDataset
from inon.trials.errors import TrialsError
from inon.trials.index import IndexRow, row_label

FOLDS_FORMAT = "inon-folds"
FOLDS_VERSION = 1
_LABELS = {"1": 1, "0": 0, "y": 1, "n": 0, "yes": 1, "no": 0, "true": 1, "false": 0}


def _label(text: str, column: str, path: Path, line: int) -> int | None:
    value = text.strip().lower()
    if not value:
        return None
    if value not in _LABELS:
        raise TrialsError(f"line {line}: {column} must be 1/0/y/n or empty, got {text!r}", path)
    return _LABELS[value]


def read_label_csv(
    path: Path,
) -> dict[tuple[str, str, int | None], tuple[int | None, int | None]]:
    """(grasped, target, trial or None for the whole pair) -> (label_in, label_on)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise TrialsError(f"cannot read labels: {error.strerror or error}", path) from error
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise TrialsError("the labels CSV is empty", path)
    header = [cell.strip().lower() for cell in rows[0]]
    required = {"grasped", "target", "in", "on"}
    if not required <= set(header):
        raise TrialsError(
            "the labels CSV needs a header with grasped,target,in,on (and optionally trial), "
            f"got {','.join(header)}",
            path,
        )
    column = {name: header.index(name) for name in header}
    out: dict[tuple[str, str, int | None], tuple[int | None, int | None]] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise TrialsError(f"line {line}: {len(row)} cells, the header has {len(header)}", path)
        trial_text = row[column["trial"]].strip() if "trial" in column else ""
        try:
            trial = int(trial_text) if trial_text else None
        except ValueError:
            raise TrialsError(
                f"line {line}: trial must be an integer, got {trial_text!r}", path
            ) from None
        key = (row[column["grasped"]].strip(), row[column["target"]].strip(), trial)
        if key in out:
            raise TrialsError(f"line {line}: {key[0]} + {key[1]} is labelled twice", path)
        labels = (
            _label(row[column["in"]], "in", path, line),
            _label(row[column["on"]], "on", path, line),
        )
        if labels == (None, None):
            raise TrialsError(f"line {line}: neither an IN nor an ON label", path)
        out[key] = labels
    if not out:
        raise TrialsError("the labels CSV has no rows", path)
    return out


def label_trials(dataset: TrialDataset, labels_csv: Path) -> dict[str, int]:
    """Set trials' labels from the CSV (a per-trial row wins over its pair's row). Every row
    must name trials in the dataset. Each trial's file and the index are rewritten together
    (atomically, file first). Returns {"trials": labelled, "pairs": with a label}."""
    wanted = read_label_csv(labels_csv)
    pairs = dataset.pairs()
    trial_numbers = {row["key"]: row["trial"] for row in dataset.index}
    updates: dict[str, tuple[int | None, int | None]] = {}
    for (grasped, target, trial), value in sorted(
        wanted.items(), key=lambda kv: kv[0][2] is not None
    ):
        keys = pairs.get((grasped, target))
        if not keys:
            raise TrialsError(f"the dataset holds no trial of {grasped} + {target}", labels_csv)
        chosen = [k for k in keys if trial is None or trial_numbers[k] == trial]
        if not chosen:
            raise TrialsError(
                f"the dataset holds no trial {trial} of {grasped} + {target}", labels_csv
            )
        for key in chosen:
            updates[key] = value
    batch: list[Any] = []
    for key, (label_in, label_on) in updates.items():
        batch.append(dataclasses.replace(dataset.get(key), label_in=label_in, label_on=label_on))
        if len(batch) == 64:
            dataset.add_many(batch, overwrite=True)
            batch = []
    if batch:
        dataset.add_many(batch, overwrite=True)
    return {"trials": len(updates), "pairs": len({k[:2] for k in wanted})}


@dataclass(frozen=True)
class Folds:
    """Objects and pairs per fold (object-disjoint), and the pairs that could not be kept."""

    objects: dict[str, str]  # name -> fold
    pairs: tuple[tuple[str, str, str], ...]  # (grasped, target, fold)
    dropped: tuple[tuple[str, str], ...]
    seed: int | None = None
    source: str = ""

    def __post_init__(self) -> None:
        for name, fold in self.objects.items():
            if fold not in FOLDS:
                raise TrialsError(f"object {name!r} is in fold {fold!r}; folds are {FOLDS}")
        for grasped, target, fold in self.pairs:
            for name in (grasped, target):
                if self.objects.get(name) != fold:
                    raise TrialsError(
                        f"pair {grasped} + {target} is in {fold} but {name} is in "
                        f"{self.objects.get(name)}: folds must not share objects"
                    )

    def to_json(self) -> dict[str, object]:
        return {
            "format": FOLDS_FORMAT,
            "version": FOLDS_VERSION,
            "source": self.source,
            "seed": self.seed,
            "objects": dict(sorted(self.objects.items())),
            "pairs": [{"grasped": g, "target": t, "fold": f} for g, t, f in self.pairs],
            "dropped": [{"grasped": g, "target": t} for g, t in self.dropped],
        }

    def counts(self) -> dict[str, dict[str, int]]:
        return {
            fold: {
                "objects": sum(1 for f in self.objects.values() if f == fold),
                "pairs": sum(1 for p in self.pairs if p[2] == fold),
            }
            for fold in FOLDS
        }


def write_folds(path: Path, folds: Folds) -> None:
    write_json(path, folds.to_json())


def read_folds(path: str | Path) -> Folds:
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise TrialsError("folds file not found", path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise TrialsError(f"unreadable folds file: {error}", path) from error
    if not isinstance(document, dict) or document.get("format") != FOLDS_FORMAT:
        raise TrialsError(f'not a folds file (no "format": "{FOLDS_FORMAT}")', path)
    if not isinstance(document.get("version"), int) or document["version"] > FOLDS_VERSION:
        raise TrialsError(f"folds version {document.get('version')!r} is not supported", path)
    try:
        return Folds(
            objects={str(k): str(v) for k, v in dict(document["objects"]).items()},
            pairs=tuple(
                (str(p["grasped"]), str(p["target"]), str(p["fold"])) for p in document["pairs"]
            ),
            dropped=tuple(
                (str(p["grasped"]), str(p["target"])) for p in document.get("dropped", [])
            ),
            seed=document.get("seed"),
            source=str(document.get("source", "")),
        )
    except TrialsError as error:
        raise TrialsError(error.reason, path) from error
    except (KeyError, TypeError, ValueError) as error:
        raise TrialsError(f"malformed folds file: {error!r}", path) from error


def _pair_relations(dataset: TrialDataset) -> dict[tuple[str, str], set[str]]:
    """Each pair's relations that its trials are labelled for."""
    out: dict[tuple[str, str], set[str]] = {}
    for row in dataset.index:
        relations = out.setdefault((row["grasped"], row["target"]), set())
        for relation in RELATIONS:
            if row_label(row, relation) is not None:
                relations.add(relation)
    return out


def split_objects(
    dataset: TrialDataset,
    *,
    shares: Sequence[float] = (0.6, 0.2, 0.2),
    seed: int = 1,
    tries: int = 500,
) -> Folds:
    """Object-disjoint folds for the dataset's labelled pairs (see the module docstring)."""
    if len(shares) != 3 or any(s <= 0 for s in shares):
        raise TrialsError(f"fold shares must be three positive numbers, got {list(shares)}")
    if tries < 1:
        raise TrialsError("tries must be at least 1")
    relations = {pair: rel for pair, rel in _pair_relations(dataset).items() if rel}
    if not relations:
        raise TrialsError(
            "no trial has a label: label them first (inon trials label)", dataset.path
        )
    needed = set().union(*relations.values())
    objects = sorted({name for pair in relations for name in pair})
    if len(objects) < 3:
        raise TrialsError(f"{len(objects)} objects cannot make three object-disjoint folds")
    total = sum(shares)
    sizes = [max(1, round(len(objects) * s / total)) for s in shares]
    sizes[0] = len(objects) - sizes[1] - sizes[2]
    if sizes[0] < 1:
        raise TrialsError(f"{len(objects)} objects are too few for these fold shares")
    rng = random.Random(seed)
    best: tuple[int, dict[str, str]] | None = None
    for _ in range(tries):
        order = objects[:]
        rng.shuffle(order)
        fold_of: dict[str, str] = {}
        for index, name in enumerate(order):
            fold_of[name] = (
                FOLDS[0]
                if index < sizes[0]
                else FOLDS[1]
                if index < sizes[0] + sizes[1]
                else FOLDS[2]
            )
        kept = [(g, t) for g, t in relations if fold_of[g] == fold_of[t]]
        ok = all(
            any(fold_of[g] == fold and relation in relations[(g, t)] for g, t in kept)
            for fold in FOLDS
            for relation in needed
        )
        if ok and (best is None or len(kept) > best[0]):
            best = (len(kept), fold_of)
    if best is None:
        raise TrialsError(
            f"no partition of the {len(objects)} objects in {tries} tries gives every fold "
            f"pairs of each relation ({', '.join(sorted(needed))}); record more pairs, or "
            "try other --shares or --tries",
            dataset.path,
        )
    fold_of = best[1]
    kept_pairs = tuple((g, t, fold_of[g]) for g, t in sorted(relations) if fold_of[g] == fold_of[t])
    dropped = tuple((g, t) for g, t in sorted(relations) if fold_of[g] != fold_of[t])
    return Folds(fold_of, kept_pairs, dropped, seed=seed, source=str(dataset.path))


def robot_pairs_from_folds(
    dataset: TrialDataset, folds: Folds, containers: Mapping[str, bool] | None = None
) -> RobotPairs:
    """The folds' pairs, each labelled from its trials in the dataset (yes when every trial
    says yes). A pair counts for IN when its trials carry IN labels (and, given `containers`,
    its target is a container); every pair needs ON labels."""
    rows: dict[tuple[str, str], list[IndexRow]] = {}
    for row in dataset.index:
        rows.setdefault((row["grasped"], row["target"]), []).append(row)
    out = []
    for grasped, target, fold in folds.pairs:
        trials = rows.get((grasped, target))
        if not trials:
            raise TrialsError(
                f"the folds name {grasped} + {target}, which the dataset lacks", dataset.path
            )
        labels: dict[str, int | None] = {}
        for relation in RELATIONS:
            values = [row_label(row, relation) for row in trials]
            if all(v is None for v in values):
                labels[relation] = None
            elif any(v is None for v in values):
                raise TrialsError(
                    f"some trials of {grasped} + {target} have no {relation.upper()} label",
                    dataset.path,
                )
            else:
                labels[relation] = int(all(v == 1 for v in values))
        if containers is not None and not containers.get(target, False):
            labels["in"] = None
        if labels["on"] is None:
            raise TrialsError(f"the trials of {grasped} + {target} have no ON label", dataset.path)
        raw = {None: "", 1: "y", 0: "n"}
        out.append(
            RobotPair(
                grasped,
                target,
                fold,
                labels["in"],
                int(labels["on"]),
                raw[labels["in"]],
                raw[labels["on"]],
            )
        )
    return RobotPairs(out)
