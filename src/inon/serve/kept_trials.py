"""Kept answers with a label -> a trial dataset (`inon trials from-kept`): the lab's own
robot's trials, in the one format every source writes, for `inon trials split` and
`inon experiment train-model`.

Each labelled answer becomes one trial: its four scans as the model was given them, its IN and
ON labels as the operator marked them (an unmarked relation stays unknown), its objects'
names resolved again through the object table (the paper's objects and the registry's),
source "kept", and the target location the request gave (if any) as the trial's. Trials are
numbered per pair in the order they were kept. Beside the index, `kept.json` says where each
trial came from: the kept answer's id, the model that answered, its answer and the target
location (null: none).

A set of 64x48 answers is a "pooled" dataset, one of 640x480 answers "full"; answers of both
sizes give a pooled dataset (the full-size scans pooled as `inon sim run` pools them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inon._io import write_json
from inon.choices import Resolution
from inon.objects import ObjectTable
from inon.serve.errors import KeptError
from inon.serve.kept import KeptAnswer, KeptStore
from inon.trials import POOL_FACTOR, POOLED_HEIGHT, POOLED_WIDTH, Trial, TrialDataset, pool
from inon.trials.errors import TrialsError
from inon.trials.trial import TargetLocation

PROVENANCE_NAME = "kept.json"
SOURCE = "kept"


@dataclass(frozen=True)
class FromKept:
    """What `trials_from_kept` wrote."""

    dataset: Path
    trials: int
    pairs: int
    label_in: int  # trials with an IN label
    label_on: int
    resolution: Resolution


def _resolution(answers: list[KeptAnswer]) -> Resolution:
    sizes = {(a.height, a.width) for a in answers}
    full = (POOLED_HEIGHT * POOL_FACTOR, POOLED_WIDTH * POOL_FACTOR)
    return "full" if sizes == {full} else "pooled"


def trials_from_kept(store_dir: str | Path, out: str | Path, objects: ObjectTable) -> FromKept:
    """Write the labelled answers of the store in `store_dir` as a new trial dataset `out`."""
    out = Path(out)
    if (out / "index.json").exists():
        raise KeptError("a trial dataset is already here; choose a new --out", out)
    with KeptStore(store_dir, recover=False) as store:
        answers = store.labelled()
        if not answers:
            raise KeptError(
                "no kept answer has a label yet: mark some on the service's /review page",
                store_dir,
            )
        resolution = _resolution(answers)
        trials: list[Trial] = []
        provenance: dict[str, object] = {}
        numbers: dict[tuple[str, str], int] = {}
        for answer in answers:
            grasped = objects.resolve(answer.grasped).name
            target = objects.resolve(answer.target).name
            number = numbers.get((grasped, target), 0)
            numbers[(grasped, target)] = number + 1
            scans = store.scans(answer)
            try:
                location = (
                    None
                    if answer.target_location is None
                    else TargetLocation.from_json(answer.target_location)
                )
            except (TrialsError, TypeError) as error:
                raise KeptError(
                    f"kept answer {answer.id}: its target location is not one: {error}", store_dir
                ) from error
            trial = Trial.of_scans(
                grasped=grasped,
                target=target,
                trial=number,
                pre=scans.pre,
                post=scans.post,
                intrinsics=None,
                label_in=answer.label_in,
                label_on=answer.label_on,
                source=SOURCE,
                target_location=location,
            )
            if resolution == "pooled" and trial.height != POOLED_HEIGHT:
                trial = pool(trial)
            trials.append(trial)
            provenance[trial.key] = {
                "kept_id": answer.id,
                "kept_at": answer.created,
                "model": answer.model,
                "answer": answer.answer,
                "target_location": answer.target_location,
            }
    dataset = TrialDataset.create(out, resolution)
    dataset.add_many(trials)
    write_json(
        out / PROVENANCE_NAME,
        {"format": "inon-kept-trials", "version": 1, "store": str(store_dir), "trials": provenance},
    )
    return FromKept(
        dataset=out,
        trials=len(trials),
        pairs=len(numbers),
        label_in=sum(t.label_in is not None for t in trials),
        label_on=sum(t.label_on is not None for t in trials),
        resolution=resolution,
    )


def kept_provenance(dataset: str | Path) -> dict[str, Any]:
    """The `kept.json` of a dataset `trials_from_kept` wrote: per trial key, where it came
    from (kept id, model, answer, target location)."""
    import json

    path = Path(dataset) / PROVENANCE_NAME
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise KeptError(f"unreadable: {error}", path) from error
    trials: dict[str, Any] = document["trials"]
    return trials
