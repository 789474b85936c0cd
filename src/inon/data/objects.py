"""The paper's object table, read from its data files (`inon.objects.ObjectTable`), and the
table every name resolves against: the paper's objects joined with a registry."""

from __future__ import annotations

from pathlib import Path

from inon.choices import FOLDS, RELATIONS
from inon.data._files import read_json
from inon.data.cache import default_data_root
from inon.data.errors import DataError
from inon.objects.registry import ObjectRegistry
from inon.objects.table import ObjectInfo, ObjectTable

SPLIT_FILE = "data/3class_object_split.json"
LANG_VIS_FILE = "data/all_data.json"


def load_objects(root: str | Path | None = None) -> ObjectTable:
    """Build the object table from the installed data (or a directory laid out as upstream)."""
    root = Path(root) if root is not None else default_data_root()
    split_path = root / SPLIT_FILE
    split = read_json(split_path)
    try:
        names: list[str] = [str(n) for n in split["names"]]
        folds = split["folds"]
        fold_of: dict[str, str] = {}
        containers: set[str] = set()
        for fold in FOLDS:
            for relation in RELATIONS:
                pairs = folds[fold][relation]
                for index in list(pairs["ob1"]) + list(pairs["ob2"]):
                    name = names[int(index)]
                    previous = fold_of.setdefault(name, fold)
                    if previous != fold:
                        raise DataError(
                            f"object {name!r} is in folds {previous} and {fold}", split_path
                        )
            containers.update(names[int(i)] for i in folds[fold]["in"]["ob2"])
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise DataError(f"unexpected structure: {exc!r}", split_path) from exc

    lv_path = root / LANG_VIS_FILE
    lang_vis = read_json(lv_path)
    try:
        lv_index = {str(n): i for i, n in enumerate(lang_vis["names"])}
        images, expressions = lang_vis["imgs"], lang_vis["res"]
    except (KeyError, TypeError) as exc:
        raise DataError(f"unexpected structure: {exc!r}", lv_path) from exc

    objects = []
    for object_id, name in enumerate(names):
        if name not in lv_index:
            raise DataError(
                f"object {name!r} of {SPLIT_FILE} has no images or expressions", lv_path
            )
        if name not in fold_of:
            raise DataError(f"object {name!r} is in no fold", split_path)
        i = lv_index[name]
        image = images[i]
        image_list = image if isinstance(image, list) else [image]
        # Upstream paths are relative to a script folder ("../data/imgs/x.jpeg").
        image_paths = tuple(root / "data" / "imgs" / Path(str(p)).name for p in image_list)
        exprs = tuple(tuple(str(t) for t in expr) for expr in expressions[i])
        if not exprs:
            raise DataError(f"object {name!r} has no referring expressions", lv_path)
        objects.append(
            ObjectInfo(object_id, name, image_paths, exprs, name in containers, fold_of[name])
        )
    return ObjectTable(objects, root)


def known_objects(
    root: str | Path | None = None, registry: ObjectRegistry | None = None
) -> ObjectTable:
    """The paper's objects (from `root`, default: the installed data) and, with a registry,
    the registered ones (and extra photos registered for the paper's)."""
    paper = load_objects(root)
    return paper if registry is None else registry.object_table(paper)
