"""The egocentric experiments on Robot Pairs: Table II (M_ego, M_ego+obj, M_ego+pre, majority
class, random) and the twelve ablation rows of Table A2, on the dev and test folds.

Works on any trial dataset that covers the Robot Pairs (the simulator's or a user's): each
Robot Pair's label (the robot's outcome, `inon.data.load_robot_pairs`) is given to every trial
of that pair found in the dataset; dataset pairs that are not Robot Pairs are ignored, and
Robot Pairs absent from the dataset are counted and reported. Each trial is one training
example; a pair's prediction is the majority vote over its trials (ties -> no).

Modules, by responsibility: `matching` (trials -> Robot Pairs, coverage, labels from trials),
`examples` (features and examples per relation and fold), `tables` (the rows as jobs, the
baselines), `render` (JSON and markdown); the calibrated model for `inon predict` is trained
by `inon.experiments.training.predictor`. Every row's model comes from
`inon.experiments.engine.models.row_model`.
"""

from inon.experiments.engine.errors import ExperimentError
from inon.experiments.tables.egocentric.examples import (
    PreparedTrials,
    labelled_examples,
    prepare_examples,
)
from inon.experiments.tables.egocentric.matching import (
    FoldCoverage,
    MatchedPair,
    match_robot_pairs,
    relabel_from_trials,
)
from inon.experiments.tables.egocentric.render import render_markdown, write_egocentric_results
from inon.experiments.tables.egocentric.tables import (
    EGO_TABLE_ROWS,
    EXPERIMENT_NAME,
    TABLE_A2_LABELS,
    TABLE_II_LABELS,
    run_egocentric_experiment,
)

__all__ = [
    "EGO_TABLE_ROWS",
    "EXPERIMENT_NAME",
    "TABLE_A2_LABELS",
    "TABLE_II_LABELS",
    "ExperimentError",
    "FoldCoverage",
    "MatchedPair",
    "PreparedTrials",
    "labelled_examples",
    "match_robot_pairs",
    "prepare_examples",
    "relabel_from_trials",
    "render_markdown",
    "run_egocentric_experiment",
    "write_egocentric_results",
]
