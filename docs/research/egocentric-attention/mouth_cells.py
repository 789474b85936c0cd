"""How many cells of M_att's mouth channel (`inon.features.relief`) each target of each fold
has, on the first trial of every Robot Pair of a trial set: min / mean / max over its pairs.

    .venv/bin/python docs/research/egocentric-attention/mouth_cells.py TRIAL_SET
"""

from __future__ import annotations

import sys
from collections import defaultdict

from inon.data.pairs import load_robot_pairs
from inon.experiments.tables.egocentric.matching import match_robot_pairs
from inon.features.relief import CHANNEL_NAMES, trial_relief
from inon.trials import TrialDataset


def main(path: str) -> None:
    dataset = TrialDataset.open(path)
    robot = load_robot_pairs()
    mouth = CHANNEL_NAMES.index("target_mouth")
    cells: dict[tuple[str, str], dict[str, int]] = defaultdict(dict)
    for relation in ("in", "on"):
        matched, _ = match_robot_pairs(dataset, robot, relation)
        for fold, pairs in matched.items():
            for pair in pairs:
                key = pair.keys[0]
                if key not in cells[(fold, pair.pair.target)]:
                    relief = trial_relief(dataset.get(key, pooled=True))
                    cells[(fold, pair.pair.target)][key] = int(relief[mouth].sum())
    print(f"{'fold':6}{'target':26}{'pairs':>6}{'min':>6}{'mean':>7}{'max':>6}")
    for (fold_name, target), counts in sorted(cells.items()):
        values = list(counts.values())
        mean = sum(values) / len(values)
        print(f"{fold_name:6}{target:26}{len(values):6}{min(values):6}{mean:7.1f}{max(values):6}")


if __name__ == "__main__":
    main(sys.argv[1])
