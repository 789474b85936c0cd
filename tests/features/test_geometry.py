"""Geometry (G) from the simulator's catalog: the facts that decide fit and support."""

from __future__ import annotations

import numpy as np
import pytest

from inon.features.errors import FeatureError
from inon.features.geometry import (
    GEOMETRY_DIM,
    OBJECT_FEATURES,
    PAIR_FEATURES,
    geometry_features,
    object_geometry,
    pair_vector,
)
from inon.objects import ObjectTable
from inon.objects.catalog import load_catalog
from inon.objects.shapes import euler_quat
from inon.sim.scene import footprint_radius


def _folds(objects: ObjectTable) -> list[list[str]]:
    return [[i.name for i in objects.in_fold(f)] for f in ("train", "dev", "test")]


def test_fit_and_support_features_follow_the_catalog_sizes() -> None:
    catalog = load_catalog()
    marble = object_geometry(catalog.resolve("063-f_marbles"))
    cup = object_geometry(catalog.resolve("065-a_cups"))
    box = object_geometry(catalog.resolve("003_cracker_box"))
    banana = object_geometry(catalog.resolve("011_banana"))
    assert cup.container and not box.container and cup.opening_depth > 0.05
    fits = PAIR_FEATURES.index("fits_opening")
    assert pair_vector(marble, cup)[fits] == 1.0
    assert pair_vector(box, cup)[fits] == 0.0  # no face of a cracker box fits a 55 mm cup
    assert pair_vector(cup, box)[fits] == 0.0  # a box has no opening
    # A banana turned end-down is narrow: its narrowest radius is far below its length.
    assert banana.narrowest_radius < banana.extents[0] / 3
    mass = PAIR_FEATURES.index("log_mass_ratio")
    assert pair_vector(marble, box)[mass] < 0 < pair_vector(box, marble)[mass]
    # The same narrowest footprint as the simulator's operator computes for its grasps.
    model = catalog.resolve("011_banana")
    radii = [footprint_radius(model, euler_quat(*e)) for e in ((0, 0, 0), (90, 0, 0), (0, 90, 0))]
    assert banana.narrowest_radius == pytest.approx(min(radii))


def test_features_are_standardised_and_shaped(objects: ObjectTable) -> None:
    folds = _folds(objects)
    names = [n for fold in folds for n in fold]
    geometry = geometry_features(names, groups=folds)
    assert geometry.objects.shape == (90, len(OBJECT_FEATURES))
    assert np.allclose(geometry.objects.mean(axis=0), 0, atol=1e-5)
    x = geometry.pairs(["063-f_marbles", "003_cracker_box"], ["065-a_cups", "065-a_cups"])
    assert x.shape == (2, GEOMETRY_DIM) and x.dtype == np.float32 and np.isfinite(x).all()
    assert not np.allclose(x[0], x[1])
    assert geometry.pairs([], []).shape == (0, GEOMETRY_DIM)
    again = geometry_features(names, groups=folds)
    assert again.digest == geometry.digest


def test_an_object_without_a_catalog_entry_is_a_clear_error() -> None:
    with pytest.raises(FeatureError, match="no simulator catalog entry"):
        geometry_features(["063-f_marbles", "999_unknown"])
