#!/usr/bin/env bash
# The robustness experiment from scratch: the training sets (default domain, randomised
# domains), the held-out shifted test sets (test-fold Robot Pairs only) and
# `inon experiment robustness` on them. Every size is a parameter (environment variables):
#
#   TRIALS         trials per Robot Pair and domain of the training sets     (default 1)
#   SHIFT_TRIALS   trials per test-fold Robot Pair of each shifted set       (default 2)
#   SEEDS, EPOCHS  training seeds and epochs of each detector                (default 5, 30)
#   WORKERS        simulation worker processes                               (default 2)
#   EXECUTOR       local or ray                                              (default local)
#   OUT            where the sets and the results go                         (default robustness)
#   INON, PYTHON   the inon command and the Python that has inon             (default inon, python)
#
# Domains: the default survey pose and sensor; a perturbed one (the camera 2 cm right, 2 cm
# back and 2 cm lower, sensor noise x2). The randomised set joins both, TRIALS trials of each
# per pair; the default set holds 2 x TRIALS default trials per pair, so both detectors train
# on as many trials. Each held-out shift lies beyond that range on one axis (the camera 5 cm
# to the other side and 6 cm higher; sensor noise x4, which also scales the arm's pose jitter
# between trials), and one takes both beyond it at once. Sets are resumable.
set -euo pipefail
TRIALS=${TRIALS:-1}
SHIFT_TRIALS=${SHIFT_TRIALS:-2}
SEEDS=${SEEDS:-5}
EPOCHS=${EPOCHS:-30}
WORKERS=${WORKERS:-2}
EXECUTOR=${EXECUTOR:-local}
OUT=${OUT:-robustness}
INON=${INON:-inon}
PYTHON=${PYTHON:-python}
HERE=$(dirname "$0")
TEST_PAIRS=${TEST_PAIRS:-$HERE/test_pairs.csv}  # the 61 test-fold Robot Pairs
TRAIN_EYE=0.02,-0.18,0.42
SHIFT_EYE=-0.05,-0.12,0.50
SHIFT_NOISE=4
mkdir -p "$OUT"
sim() { $INON sim run --workers "$WORKERS" --executor "$EXECUTOR" "$@"; }

sim --out "$OUT/default" --pairs robot --trials $((2 * TRIALS))
sim --out "$OUT/perturbed" --pairs robot --trials "$TRIALS" --survey "$TRAIN_EYE" --noise-scale 2
if [ ! -e "$OUT/randomised/index.json" ]; then
  $PYTHON "$HERE/merge_sets.py" "$OUT/randomised" "$OUT/default" "$OUT/perturbed" --trials "$TRIALS"
fi
sim --out "$OUT/shift-camera" --pairs "$TEST_PAIRS" --trials "$SHIFT_TRIALS" --survey "$SHIFT_EYE"
sim --out "$OUT/shift-noise" --pairs "$TEST_PAIRS" --trials "$SHIFT_TRIALS" --noise-scale "$SHIFT_NOISE"
sim --out "$OUT/shift-all" --pairs "$TEST_PAIRS" --trials "$SHIFT_TRIALS" \
  --survey "$SHIFT_EYE" --noise-scale "$SHIFT_NOISE"

$INON experiment robustness \
  --train default="$OUT/default" --train randomised="$OUT/randomised" \
  --shift camera="$OUT/shift-camera" --shift noise="$OUT/shift-noise" \
  --shift all="$OUT/shift-all" --seeds "$SEEDS" --epochs "$EPOCHS" --out "$OUT/results"
