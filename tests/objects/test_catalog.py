from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.objects import ObjectTable
from inon.objects.catalog import Catalog, load_catalog, read_catalog_file
from inon.objects.errors import CatalogError


def test_every_dataset_object_is_in_the_catalog(catalog: Catalog, objects: ObjectTable) -> None:
    assert set(objects.names) <= set(catalog.names)
    for name in objects.names:
        model = catalog.resolve(name)
        assert model.source in ("calli2015", "ycb-web", "estimate")
        low, high = model.bounds()
        size = [h - lo for lo, h in zip(low, high, strict=True)]
        # Real tabletop sizes: from a 2 mm key to a 46 cm skillet with handle, base at z = 0.
        assert all(0.001 < s < 0.5 for s in size), (name, size)
        assert abs(low[2]) < 0.001, name


def test_the_dataset_vessels_are_hollow(catalog: Catalog) -> None:
    for name in (
        "065-a_cups",
        "065-j_cups",
        "024_bowl",
        "025_mug",
        "019_pitcher_base",
        "023_wine_glass",
        "029_plate",
        "027-skillet",
    ):
        opening = catalog.resolve(name).opening
        assert opening is not None, name
        assert 0 < opening.floor_z < opening.rim_z
    small, large = catalog.resolve("065-a_cups").opening, catalog.resolve("065-j_cups").opening
    assert small is not None and large is not None
    assert small.inner_radius < large.inner_radius
    for solid in ("002_master_chef_can", "003_cracker_box", "055_baseball", "048_hammer"):
        assert catalog.resolve(solid).opening is None


def test_unknown_object_names_the_closest(catalog: Catalog) -> None:
    with pytest.raises(CatalogError, match="unknown object '065-a_cup'.*065-a_cups"):
        catalog.resolve("065-a_cup")


def _write_catalog(path: Path, objects: list[dict]) -> Path:
    path.write_text(json.dumps({"format": "inon-sim-catalog", "version": 1, "objects": objects}))
    return path


def _cup(name: str = "my_cup", **shape: float) -> dict:
    return {
        "name": name,
        "mass": 0.05,
        "colors": [[0.2, 0.4, 0.9]],
        "material": "plastic",
        "source": "measured",
        "shape": {
            "type": "container",
            "top_radius": 0.04,
            "bottom_radius": 0.035,
            "height": 0.08,
            "wall": 0.003,
            "bottom": 0.004,
            **shape,
        },
    }


@pytest.mark.parametrize(
    "shape, reason",
    [
        ({"wall": 0.03}, "walls would fill the opening"),
        ({"top_radius": -0.04}, "impossible"),
        ({"height": 80.0}, "impossible"),  # millimetres typed as metres
        ({"bottom": 0.09}, "not below the rim"),
    ],
)
def test_impossible_dimensions_are_refused(tmp_path: Path, shape: dict, reason: str) -> None:
    path = _write_catalog(tmp_path / "mine.json", [_cup(**shape)])
    with pytest.raises(CatalogError, match=reason) as caught:
        read_catalog_file(path)
    assert caught.value.path == path
    assert "my_cup" in str(caught.value)


def test_a_user_catalog_adds_objects(tmp_path: Path) -> None:
    path = _write_catalog(tmp_path / "mine.json", [_cup("big_blue_cup")])
    merged = load_catalog([path])
    assert merged.resolve("big_blue_cup").opening is not None
    assert "065-a_cups" in merged
    result = CliRunner().invoke(app, ["sim", "catalog", "--catalog", str(path)])
    assert result.exit_code == 0, result.output
    assert "big_blue_cup" in result.output and "container" in result.output


def test_bad_catalog_file_is_one_error_line(tmp_path: Path) -> None:
    path = _write_catalog(tmp_path / "mine.json", [_cup(wall=0.05)])
    result = CliRunner().invoke(app, ["sim", "catalog", "--catalog", str(path)])
    assert result.exit_code == 1
    assert result.output.startswith("error: ") and "mine.json" in result.output
    (tmp_path / "broken.json").write_text("{not json")
    result = CliRunner().invoke(app, ["sim", "catalog", "--catalog", str(tmp_path / "broken.json")])
    assert result.exit_code == 1 and "not valid JSON" in result.output
