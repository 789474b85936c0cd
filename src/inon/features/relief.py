"""The target-relative RGB-D input of the attention model (`inon.models.ego_attention`).

The paper's input (`inon.features.rgbd`) gives the post scan's colour and the change between
the scans. What decides IN / ON is *where* O_G came to rest relative to O_T: inside its
outline, below its rim, above its top, or beside it on the table. This input makes that
explicit, from the same two scans (pooled to 64x48 first, as the paper's):

- the table's depth in each image row of each scan, estimated as the median of the row's
  valid depths (the objects fill a minority of any row; the camera's pitch changes the
  table's depth along the rows, hardly along a row);
- relief: how far in front of its scan's table each cell is (table depth minus depth), in
  the pre scan (O_T alone) and the post scan; O_T's rim is the highest relief of its outline
  in the pre scan. Both enter relative to the rim (metres x 10): the pre scan's inside the
  outline (0 on a flat top, negative inside an open container's mouth: whether O_T can hold
  anything at all), and the post scan's everywhere, floored RIM_FLOOR_M below the rim (is O_G
  below O_T's rim or above it; how tall O_T stands, by which the six training containers are
  told apart, is not given);
- the depth change (post minus pre relief's negative: post minus pre depth with the re-scan's
  tilt taken out, metres x 10) and the colour change (the distance between the pre and post
  chromaticities, as in the paper's colour input);
- O_T's footprint found in the pre scan: cells standing more than 1 cm in front of the table,
  with the holes such a ring leaves filled (a plate's or a skillet's dish lies less than 1 cm
  above the table, so only its rim stands out; what lies within the rim is the target's too);
- O_T's mouth, from the pre scan alone: the cells of the footprint lying at least
  MOUTH_MIN_DEPTH_M below the highest relief of the footprint in each of the four directions
  along their row and column (left, right, above, below). A cup's or a glass's inside, or a
  dish, is walled in on all four sides; the top of a closed can or box is not (from the survey
  pose its near side face stands lower than its top, with nothing higher beyond it). Whether
  O_T can hold anything, and where, is then in the input, not in what O_T looks like.

Then the attention: the window of WINDOW x WINDOW cells (about 23 cm square from the survey
pose) centred on the footprint's centre in the pre scan (the middle of the scan when no outline
is found), kept inside the scan. Six channels (6, 32, 32), float32; a cell without valid depth
reads 0 (no relief, no change).
No colour of either object enters: the test fold's objects are new, and a colour is what a
network memorises a training object by.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from inon.features.rgbd import PooledScans, RgbdFeatureError, chromaticity, pooled_scans
from inon.trials import POOLED_WIDTH, Trial
from inon.trials.location import ImageLocation, TargetLocation, in_image

RELIEF_CHANNELS = 6
RELIEF_SCALE = 10.0  # metres -> decimetres: values of order 1 for the convolutions
OUTLINE_MIN_HEIGHT_M = 0.01
RIM_FLOOR_M = 0.03  # the post scan's relief is read down to this far below O_T's rim
MOUTH_MIN_DEPTH_M = 0.01  # a mouth cell lies this far below O_T's relief on all four sides
CHANNEL_NAMES = (
    "pre_below_rim",
    "post_above_rim",
    "depth_change",
    "color_change",
    "target_outline",
    "target_mouth",
)
WINDOW = 32  # cells of the window around O_T
# A candidate target: a connected part of the footprint of at least this many cells (a 64x48
# cell is ~7 mm square from the survey pose: 6 cells, ~3 cm^2, is smaller than any catalog
# object seen from above and larger than the specks that depth noise raises).
MIN_CANDIDATE_CELLS = 6
# Parts of the footprint at most this many cells apart are one candidate: a single object's
# parts often stand out apart, split by a lower part under 1 cm above the table (scissors'
# blades and handles, a hammer's head and handle, a spray bottle's trigger): 5 of 60 drawn
# simulated single-object pre scans split so, with gaps of 1-2 cells (~1.5 cm).
JOIN_GAP_CELLS = 2
# A target location picks the candidate it lies in, else the nearest one up to this many cells
# away (~4 cm: a 3D point from a hand-eye calibration a few centimetres off still finds it).
SNAP_CELLS = 6.0
SOURCES = ("given", "found", "several candidates", "not found", "whole image")
SEVERAL_CANDIDATES = "several candidate targets: give the target location"

Centre = tuple[float, float]  # (row, column) in cells
Box = tuple[int, int, int, int]  # (u0, v0, u1, v1) in pixels, the end excluded


def table_depth(depth: np.ndarray) -> np.ndarray:
    """(N, H, W) depths (NaN invalid) -> (N, H, 1): each row's median valid depth (NaN when
    a row has none).

    The very value `np.nanmedian(depth, axis=2, keepdims=True)` gives (the mean of the two
    middle values, in the depths' dtype) from one sort, which puts NaN last: nanmedian's masked
    arrays took a tenth of a 640x480 prediction."""
    depth = np.asarray(depth)
    ordered = np.sort(depth, axis=2)
    counts = (~np.isnan(depth)).sum(axis=2, keepdims=True)
    high = np.maximum(counts // 2, 0)
    low = np.maximum((counts - 1) // 2, 0)
    middle = np.take_along_axis(ordered, low, axis=2) + np.take_along_axis(ordered, high, axis=2)
    median = middle / middle.dtype.type(2)
    median[counts == 0] = np.nan
    return median


def _relief_from_pooled(
    pre_rgb: np.ndarray,
    post_rgb: np.ndarray,
    pre_depth: np.ndarray,
    post_depth: np.ndarray,
    footprints: Callable[[np.ndarray], tuple[np.ndarray, list[Centre | None]]] | None = None,
) -> np.ndarray:
    """Pooled (N, 48, 64, 3) colours and (N, 48, 64) depths -> (N, 6, 32, 32). footprints:
    the pre scans' relief (N, 48, 64) -> O_T's footprints (N, 48, 64) bool and the windows'
    centres; default: every raised cell of a scan, holes filled (`target_footprint`)."""
    pre_depth = np.asarray(pre_depth, np.float32)
    post_depth = np.asarray(post_depth, np.float32)
    # Each scan against its own table: the arm's re-scan wobble tilts the whole post scan by a
    # few millimetres (a ramp along the columns), which the row medians take out.
    pre_relief = table_depth(pre_depth) - pre_depth
    post_relief = table_depth(post_depth) - post_depth
    change = pre_relief - post_relief  # post minus pre depth, with the wobble taken out
    color = np.sqrt(np.square(chromaticity(post_rgb) - chromaticity(pre_rgb)).sum(axis=-1))
    if footprints is None:
        footprint = target_footprint(pre_relief > OUTLINE_MIN_HEIGHT_M)
        centres: list[Centre | None] = [None] * len(footprint)
    else:
        footprint, centres = footprints(pre_relief)
    outline = footprint.astype(np.float32)
    mouth = target_mouth(pre_relief, footprint).astype(np.float32)
    rim = rim_height(pre_relief, footprint)
    pre_below = np.where(footprint, pre_relief - rim, 0.0)
    post_above = np.maximum(post_relief - rim, -RIM_FLOOR_M)  # NaN stays NaN
    scale = np.float32(RELIEF_SCALE)
    stacked = np.stack(
        [pre_below * scale, post_above * scale, change * scale, color, outline, mouth], axis=1
    )
    stacked = np.nan_to_num(stacked, nan=0.0)
    placed = [target_window(cells, centre=c) for cells, c in zip(outline, centres, strict=True)]
    windows = [stacked[i, :, rows, cols] for i, (rows, cols) in enumerate(placed)]
    return np.ascontiguousarray(np.stack(windows), dtype=np.float32)


def target_footprint(outline: np.ndarray) -> np.ndarray:
    """(N, H, W) cells standing out of the table -> the same with each scan's enclosed holes
    filled (a ring's inside is the ring's object's): every cell is in the footprint but those
    the scan's border reaches through cells outside the outline (4-connected)."""
    outline = np.asarray(outline, bool)
    free = ~outline
    reached = np.zeros_like(free)
    reached[:, [0, -1], :] = free[:, [0, -1], :]
    reached[:, :, [0, -1]] |= free[:, :, [0, -1]]
    # The border's reach spreads through whole runs of free cells at a time, along the rows
    # and then along the columns, until it stops: the very cells a one-cell-a-step flood
    # reaches, in a few steps instead of one a cell of the longest path.
    along_rows, along_columns = _free_runs(free), _free_runs(free.transpose(0, 2, 1))
    while True:
        grown = _spread(reached, *along_rows)
        grown = _spread(grown.transpose(0, 2, 1), *along_columns).transpose(0, 2, 1)
        if np.array_equal(grown, reached):
            return ~reached
        reached = grown


def _free_runs(free: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """(N, H, W) free cells -> (each cell's run number along its row (0: not free), the free
    mask, the number of runs)."""
    starts = free.copy()
    starts[:, :, 1:] &= ~free[:, :, :-1]
    runs = np.cumsum(starts.ravel()).reshape(free.shape)
    return np.where(free, runs, 0), free, int(runs.flat[-1]) if runs.size else 0


def _spread(reached: np.ndarray, runs: np.ndarray, free: np.ndarray, count: int) -> np.ndarray:
    """Every free cell of a run (along the rows) that holds a reached cell, reached."""
    hit = np.zeros(count + 1, bool)
    hit[runs[reached & free]] = True
    hit[0] = False
    return hit[runs]


def target_mouth(
    relief: np.ndarray, footprint: np.ndarray, depth: float = MOUTH_MIN_DEPTH_M
) -> np.ndarray:
    """(N, H, W) relief (NaN invalid) and footprint -> (N, H, W) bool: footprint cells lying at
    least `depth` below the footprint's highest relief to their left, right, above and below
    (a cell without valid depth is not one)."""
    walled = np.where(footprint & np.isfinite(relief), relief, -np.inf)
    left = np.maximum.accumulate(walled, axis=2)
    right = np.maximum.accumulate(walled[:, :, ::-1], axis=2)[:, :, ::-1]
    above = np.maximum.accumulate(walled, axis=1)
    below = np.maximum.accumulate(walled[:, ::-1], axis=1)[:, ::-1]
    wall = np.minimum(np.minimum(left, right), np.minimum(above, below))
    with np.errstate(invalid="ignore"):
        return footprint & np.isfinite(relief) & (relief <= wall - depth)


def rim_height(relief: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(N, H, W) relief and outline -> (N, 1, 1): the highest relief within each outline (0
    without one)."""
    masked = np.where(outline, np.nan_to_num(relief, nan=0.0), -np.inf).reshape(len(relief), -1)
    rim = masked.max(axis=1) if masked.shape[1] else np.zeros(len(relief))
    return np.where(np.isfinite(rim), rim, 0.0).astype(np.float32)[:, None, None]


def target_window(
    outline: np.ndarray, size: int = WINDOW, *, centre: tuple[float, float] | None = None
) -> tuple[slice, slice]:
    """Rows and columns of the size x size window centred on the outline's centre (the scan's
    middle without one; `centre` (row, column) instead when given), moved inside the (H, W)
    scan."""
    height, width = outline.shape
    if size > min(height, width):
        raise ValueError(f"a {size}-cell window does not fit a {width}x{height} scan")
    if centre is not None:
        centre_y, centre_x = centre
    else:
        ys, xs = np.nonzero(outline)
        centre_y = float(ys.mean()) if len(ys) else (height - 1) / 2
        centre_x = float(xs.mean()) if len(xs) else (width - 1) / 2
    top = int(np.clip(round(centre_y - (size - 1) / 2), 0, height - size))
    left = int(np.clip(round(centre_x - (size - 1) / 2), 0, width - size))
    return slice(top, top + size), slice(left, left + size)


def relief_features(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> np.ndarray:
    """The target-relative input of one trial: scans as `inon.features.rgbd.rgbd_features`
    takes them (480x640 or 48x64) -> (6, 32, 32) float32."""
    rgb_0, rgb_1, depth_0, depth_1 = pooled_scans(pre_rgb, post_rgb, pre_depth, post_depth)
    return _relief_from_pooled(rgb_0[None], rgb_1[None], depth_0[None], depth_1[None])[0]


def trial_relief(trial: Trial) -> np.ndarray:
    """`relief_features` of a Trial (full size or pooled)."""
    return relief_features(trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth)


def aimed_location(location: TargetLocation) -> TargetLocation | None:
    """A trial's recorded target location as a robot aiming at O_T gives it: O_T's centre as
    a pixel (not the box of its visible pixels, which no robot knows); the box when that
    centre lies outside the image (O_T partly out of view), None when neither is there."""
    size = location.image_size
    if location.pixel is not None and size is not None:
        u, v = location.pixel
        if -0.5 <= u < size[0] - 0.5 and -0.5 <= v < size[1] - 0.5:
            return TargetLocation(pixel=location.pixel, image_size=size)
    if location.box is not None and size is not None:
        return TargetLocation(box=location.box, image_size=size)
    return None


def given_relief(trial: Trial) -> np.ndarray:
    """`relief_features` of a Trial with the window at its recorded target location
    (`aimed_location`: where O_T's centre is, the other candidate targets taken out), as
    `inon predict` reads a scan given a location; found in the pre scan when the trial records
    none it can use."""
    aimed = None if trial.target_location is None else aimed_location(trial.target_location)
    scans = (trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth)
    features, _ = located_relief(*scans, location=aimed)
    return features


def relief_features_batch(
    pre_rgb: Sequence[np.ndarray],
    post_rgb: Sequence[np.ndarray],
    pre_depth: Sequence[np.ndarray],
    post_depth: Sequence[np.ndarray],
) -> np.ndarray:
    """`relief_features` of N trials (per-trial arrays, 640x480 or 64x48) -> (N, 6, 32, 32)."""
    if not len(pre_rgb) == len(post_rgb) == len(pre_depth) == len(post_depth):
        raise RgbdFeatureError("batch inputs differ in length")
    if not len(pre_rgb):
        return np.zeros((0, RELIEF_CHANNELS, WINDOW, WINDOW), np.float32)
    return np.stack(
        [
            relief_features(*scans)
            for scans in zip(pre_rgb, post_rgb, pre_depth, post_depth, strict=True)
        ]
    )


def trials_relief(trials: Sequence[Trial]) -> np.ndarray:
    """`relief_features` of N Trials -> (N, 6, 32, 32) float32."""
    return relief_features_batch(
        [t.pre_rgb for t in trials],
        [t.post_rgb for t in trials],
        [t.pre_depth for t in trials],
        [t.post_depth for t in trials],
    )


@dataclass(frozen=True)
class LookedAt:
    """Where the attention looked, in the pixels of the colour image it was given (640x480, or
    64x48 for pooled scans): boxes (u0, v0, u1, v1), the end excluded.

    box: the window the model read (32x32 cells of the pooled scan). source: "given" (a target
    location chose it), "found" (one candidate target in the pre scan), "several candidates"
    (more than one, and no location: the answer abstains), "not found" (nothing stands out of
    the table: the window as without a target), "whole image" (a model that reads the whole
    scan, the paper's M_ego). footprint: the bounding box of the target it attended to (None
    when it found none). candidates: each candidate target's bounding box.
    """

    box: Box
    source: str
    footprint: Box | None
    candidates: tuple[Box, ...]
    image_size: tuple[int, int]  # (width, height) of the image the boxes are in

    @property
    def several(self) -> bool:
        return self.source == "several candidates"

    def to_json(self) -> dict[str, object]:
        return {
            "box": list(self.box),
            "source": self.source,
            "footprint": None if self.footprint is None else list(self.footprint),
            "candidates": [list(box) for box in self.candidates],
            "image_size": list(self.image_size),
        }


def whole_image(width: int, height: int) -> LookedAt:
    """What a model that reads the whole scan looked at."""
    return LookedAt((0, 0, width, height), "whole image", None, (), (width, height))


@dataclass(frozen=True)
class _Choice:
    footprint: np.ndarray  # (H, W) bool: the footprint the input carries
    centre: Centre | None  # the window's centre; None: the footprint's centre
    source: str
    target: int  # the chosen component's label (0: none)
    labels: np.ndarray  # (H, W) int: 0 off the footprint, 1..K its connected parts
    candidates: tuple[int, ...]  # labels of the parts of at least MIN_CANDIDATE_CELLS


def footprint_components(footprint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool -> (labels (H, W) int32: 0 outside, 1..K the 8-connected parts numbered
    in the reading order of their first cell; sizes (K + 1,): cells per label, [0] unused).
    Runs of cells along each row are joined with the touching runs of the next row."""
    mask = np.asarray(footprint, bool)
    height, width = mask.shape
    edges = np.diff(np.pad(mask, ((0, 0), (1, 1))).view(np.int8), axis=1)
    rows, starts = np.nonzero(edges == 1)
    ends = np.nonzero(edges == -1)[1]  # paired with the starts: both in reading order
    parent = list(range(len(rows)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    first = np.searchsorted(rows, np.arange(height + 1)).tolist()
    starts_list, ends_list = starts.tolist(), ends.tolist()
    for row in range(height - 1):
        for i in range(first[row], first[row + 1]):
            for j in range(first[row + 1], first[row + 2]):
                # 8-connected: runs of next rows touch when they overlap or meet at a corner
                if starts_list[j] <= ends_list[i] and starts_list[i] <= ends_list[j]:
                    a, b = root(i), root(j)
                    if a != b:
                        parent[max(a, b)] = min(a, b)
    labels = np.zeros((height, width), np.int32)
    numbers: dict[int, int] = {}
    for i, row in enumerate(rows.tolist()):
        number = numbers.setdefault(root(i), len(numbers) + 1)
        labels[row, starts_list[i] : ends_list[i]] = number
    sizes = np.bincount(labels.ravel(), minlength=len(numbers) + 1)
    return labels, sizes


def _dilated(mask: np.ndarray, cells: int) -> np.ndarray:
    """(H, W) bool grown by `cells` in each direction (a (2 cells + 1) square)."""
    grown = mask.copy()
    for _ in range(cells):
        step = grown.copy()
        step[1:] |= grown[:-1]
        step[:-1] |= grown[1:]
        step[:, 1:] |= step[:, :-1].copy()
        step[:, :-1] |= step[:, 1:].copy()
        grown = step
    return grown


def _choose(relief: np.ndarray, location: ImageLocation | None, factor: int) -> _Choice:
    """O_T's footprint in one pooled pre scan's relief (H, W), at `location` (in the pixels of
    the image given, `factor` pixels a cell) or found without one."""
    footprint = target_footprint((relief > OUTLINE_MIN_HEIGHT_M)[None])[0]
    labels, _ = footprint_components(_dilated(footprint, JOIN_GAP_CELLS // 2))
    labels = np.where(footprint, labels, 0)  # parts a gap of JOIN_GAP_CELLS apart are one
    sizes = np.bincount(labels.ravel(), minlength=int(labels.max()) + 1)
    candidates = tuple(int(k) for k in np.nonzero(sizes >= MIN_CANDIDATE_CELLS)[0] if k)
    if location is None:
        source = {0: "not found", 1: "found"}.get(len(candidates), "several candidates")
        target = candidates[0] if len(candidates) == 1 else 0
        return _Choice(footprint, None, source, target, labels, candidates)
    # pixel centres at whole numbers in both grids: a cell's centre is pixel (k + 0.5) f - 0.5
    row, col = (location.v + 0.5) / factor - 0.5, (location.u + 0.5) / factor - 0.5
    target = _nearest(labels, candidates, row, col, location.box, factor)
    if not target:  # nothing stands out there: look at the location itself, no outline
        return _Choice(np.zeros_like(footprint), (row, col), "given", 0, labels, candidates)
    others = np.isin(labels, [k for k in candidates if k != target])
    return _Choice(footprint & ~others, None, "given", target, labels, candidates)


def _nearest(
    labels: np.ndarray,
    candidates: Sequence[int],
    row: float,
    col: float,
    box: tuple[float, float, float, float] | None,
    factor: int,
) -> int:
    """The candidate a location names (0: none): with a box, the one with the most cells
    (their centres) inside it; else, or when none is inside, the one that holds the location's
    cell, else the smallest whose bounding box holds it, else the nearest within SNAP_CELLS."""
    if not candidates:
        return 0
    height, width = labels.shape
    ys, xs = np.nonzero(labels)
    owner = labels[ys, xs]
    if box is not None:
        u0, v0, u1, v1 = (edge / factor for edge in box)
        inside = (xs + 0.5 >= u0) & (xs + 0.5 < u1) & (ys + 0.5 >= v0) & (ys + 0.5 < v1)
        counts = {k: int((inside & (owner == k)).sum()) for k in candidates}
        best = max(counts.values())
        if best:
            return min(k for k in candidates if counts[k] == best)
    y, x = int(np.clip(round(row), 0, height - 1)), int(np.clip(round(col), 0, width - 1))
    if labels[y, x] in candidates:
        return int(labels[y, x])
    around = []  # candidates whose bounding box holds the cell (a plate's ring open at a side)
    for k in candidates:
        ky, kx = ys[owner == k], xs[owner == k]
        if ky.min() <= y <= ky.max() and kx.min() <= x <= kx.max():
            around.append(((ky.max() - ky.min() + 1) * (kx.max() - kx.min() + 1), k))
    if around:
        return int(min(around)[1])
    distance = np.hypot(ys - row, xs - col)
    nearest = {k: float(distance[owner == k].min()) for k in candidates}
    chosen = min(candidates, key=lambda k: (nearest[k], k))
    return chosen if nearest[chosen] <= SNAP_CELLS else 0


def _cell_box(labels: np.ndarray, label: int, factor: int) -> Box:
    ys, xs = np.nonzero(labels == label)
    return (
        int(xs.min()) * factor,
        int(ys.min()) * factor,
        (int(xs.max()) + 1) * factor,
        (int(ys.max()) + 1) * factor,
    )


def window_box(window: tuple[slice, slice], factor: int) -> Box:
    """A window's (rows, columns) of cells -> its (u0, v0, u1, v1) in the pixels of an image
    `factor` times the pooled scan's size."""
    rows, cols = window
    return (cols.start * factor, rows.start * factor, cols.stop * factor, rows.stop * factor)


def located_relief(
    pre_rgb: np.ndarray,
    post_rgb: np.ndarray,
    pre_depth: np.ndarray,
    post_depth: np.ndarray,
    location: TargetLocation | None = None,
) -> tuple[np.ndarray, LookedAt]:
    """`relief_features` of one trial with the window at a target location (None: O_T found
    in the pre scan, which gives `relief_features`' very numbers), and where it looked.

    With a location the footprint is the candidate target (connected part of the footprint)
    at it or nearest it, the other candidates taken out; the window centres on it as training
    centred it on the target alone. A TrialsError when the location lies outside the image."""
    height, width = np.shape(pre_rgb)[:2]
    image = None if location is None else in_image(location, width, height)
    pooled = pooled_scans(pre_rgb, post_rgb, pre_depth, post_depth)
    return _located_relief_of_pooled(pooled, (int(width), int(height)), image)


def located_relief_of_pooled(
    pooled: PooledScans, image_size: tuple[int, int], location: TargetLocation | None = None
) -> tuple[np.ndarray, LookedAt]:
    """`located_relief` of a trial already through `pooled_scans`, whose scans were
    image_size (width, height) pixels: the same numbers, without pooling it again."""
    width, height = image_size
    image = None if location is None else in_image(location, width, height)
    return _located_relief_of_pooled(pooled, image_size, image)


def _located_relief_of_pooled(
    pooled: PooledScans, image_size: tuple[int, int], image: ImageLocation | None
) -> tuple[np.ndarray, LookedAt]:
    rgb_0, rgb_1, depth_0, depth_1 = pooled
    width, height = image_size
    factor = width // POOLED_WIDTH
    choices: list[_Choice] = []

    def footprints(relief: np.ndarray) -> tuple[np.ndarray, list[Centre | None]]:
        choices.append(_choose(relief[0], image, factor))
        return choices[0].footprint[None], [choices[0].centre]

    features = _relief_from_pooled(
        rgb_0[None], rgb_1[None], depth_0[None], depth_1[None], footprints=footprints
    )[0]
    choice = choices[0]
    window = target_window(choice.footprint, centre=choice.centre)
    return features, LookedAt(
        box=window_box(window, factor),
        source=choice.source,
        footprint=_cell_box(choice.labels, choice.target, factor) if choice.target else None,
        candidates=tuple(_cell_box(choice.labels, k, factor) for k in choice.candidates),
        image_size=(width, height),
    )
