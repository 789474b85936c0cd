#!/usr/bin/env bash
# The robustness experiment from scratch: two training sets (today's default domain, and the
# "randomised" domains of `inon sim run --domain`), a hard evaluation set of the randomised
# domains, and held-out shifted test sets (test-fold Robot Pairs only), each shift taking one
# domain axis to its top level, beyond the randomised range (and one taking all at once);
# then `inon experiment robustness` on them. Sizes are environment variables:
#
#   TRIALS         trials per Robot Pair of each training set                (default 1)
#   SHIFT_TRIALS   trials per test-fold Robot Pair of each test set          (default 1)
#   SEEDS, EPOCHS  training seeds and epochs of each detector                (default 5, 30)
#   WORKERS        simulation worker processes                               (default 3)
#   EXECUTOR       local or ray                                              (default local)
#   OUT            where the sets and the results go                         (default robustness)
#   SHIFTS         which shifted sets to make and test           (default: all clutter camera
#                                                         sensor material appearance)
#   INON           the inon command                                          (default inon)
#   FOLD           test, or dev: the hard and shifted sets made for the dev-fold Robot Pairs
#                  (dev_pairs.csv, under OUT/dev) and scored with --fold dev, to choose a
#                  setting on without reading a test result                  (default test)
#   ROW, AUGMENT   the row the detectors train and its --augment     (default Ego att, none)
#
# Sets are resumable: a rerun simulates only what is missing.
set -euo pipefail
TRIALS=${TRIALS:-1}
SHIFT_TRIALS=${SHIFT_TRIALS:-1}
SEEDS=${SEEDS:-5}
EPOCHS=${EPOCHS:-30}
WORKERS=${WORKERS:-3}
EXECUTOR=${EXECUTOR:-local}
OUT=${OUT:-robustness}
SHIFTS=${SHIFTS:-all clutter camera sensor material appearance}
INON=${INON:-inon}
FOLD=${FOLD:-test}
ROW=${ROW:-Ego att}
AUGMENT=${AUGMENT:-none}
case "$FOLD" in
  test) PAIRS=${TEST_PAIRS:-$(dirname "$0")/test_pairs.csv}; SETS="$OUT" ;;  # 61 test-fold pairs
  dev) PAIRS=$(dirname "$0")/dev_pairs.csv; SETS="$OUT/dev" ;;  # the 99 dev-fold pairs
  *) echo "FOLD must be test or dev, not $FOLD" >&2; exit 2 ;;
esac
mkdir -p "$OUT" "$SETS"
sim() { $INON sim run --workers "$WORKERS" --executor "$EXECUTOR" "$@"; }

declare -A AXIS=(
  [all]="--domain clutter=4 --domain camera=3 --domain sensor=azure_kinect --domain appearance=3 --domain material=3"
  [clutter]="--domain clutter=4"
  [camera]="--domain camera=3"
  [sensor]="--domain sensor=azure_kinect"
  [material]="--domain material=3"
  [appearance]="--domain appearance=3"
)

sim --out "$OUT/default" --pairs robot --trials "$TRIALS"
sim --out "$OUT/randomised" --pairs robot --trials "$TRIALS" --domain randomised
sim --out "$SETS/hard" --pairs "$PAIRS" --trials "$SHIFT_TRIALS" --domain hard
shifts=()
for name in $SHIFTS; do
  # shellcheck disable=SC2086  # the axis options are words on purpose
  sim --out "$SETS/shift-$name" --pairs "$PAIRS" --trials "$SHIFT_TRIALS" \
    --domain randomised ${AXIS[$name]}
  shifts+=(--shift "$name=$SETS/shift-$name")
done

$INON experiment robustness --train default="$OUT/default" --train randomised="$OUT/randomised" \
  --eval hard="$SETS/hard" "${shifts[@]}" --row "$ROW" --augment "$AUGMENT" --fold "$FOLD" \
  --seeds "$SEEDS" --epochs "$EPOCHS" --out "$SETS/results"
