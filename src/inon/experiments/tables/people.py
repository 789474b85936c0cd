"""The "people" row: how often three people's majority judgement agrees with the robot.

`src/human_exec_gt` holds each person's answer (in / on / no / same) for every pair of dev and
test objects. A person says IN when they answer "in", and ON when they answer "on" or "in"
(the dev and test labels count an object inside as ON too, so both readings of the robot's ON
labels agree there). A pair's people answer is the majority of those who answered (a tie is
no, as the trial vote); pairs nobody answered are left out and counted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from inon.choices import EVAL_FOLDS, EvalFold, Relation
from inon.data.pairs import HumanJudgement, RobotPair
from inon.experiments.engine.spec import paper_value
from inon.records import Record, Stats

PEOPLE_ROW = "people"


def says_yes(answer: str, relation: str) -> bool:
    return answer == "in" if relation == "in" else answer in ("on", "in")


def people_answers(
    judgements: Sequence[HumanJudgement], relation: str
) -> dict[tuple[str, str, str], int]:
    """(fold, grasped, target) -> the people's majority answer (1 yes / 0 no)."""
    votes: dict[tuple[str, str, str], list[bool]] = {}
    for j in judgements:
        votes.setdefault((j.fold, j.grasped, j.target), []).append(says_yes(j.answer, relation))
    return {key: int(sum(v) * 2 > len(v)) for key, v in votes.items()}


def people_records(
    table: str,
    judgements: Sequence[HumanJudgement],
    folds: Mapping[EvalFold, Sequence[RobotPair]],
    relation: Relation,
) -> list[Record]:
    """The people row for dev and test: agreement with the robot's labels (in use)."""
    answers = people_answers(judgements, relation)
    out = []
    for fold in EVAL_FOLDS:
        pairs = folds[fold]
        found = [
            (answers[(fold, p.grasped, p.target)], int(p.label(relation) or 0))
            for p in pairs
            if (fold, p.grasped, p.target) in answers
        ]
        if not found:
            continue  # nobody answered any pair of this fold
        accuracy = sum(a == b for a, b in found) / len(found)
        stats = Stats.single(accuracy)
        paper = paper_value(table, fold, PEOPLE_ROW, relation)
        answered = {"people": {"pairs_answered": len(found), "pairs": len(pairs)}}
        out.append(Record(table, fold, PEOPLE_ROW, relation, stats, stats, paper, details=answered))
    return out
