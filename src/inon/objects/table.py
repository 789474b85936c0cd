"""The object table: each object's id, name, photos, expressions, container flag and fold.

Everything that names an object goes through `ObjectTable.resolve`, so a misspelled name fails
in one place with one clear message.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from inon.choices import FOLDS
from inon.objects.errors import ObjectError, UnknownObjectError


@dataclass(frozen=True)
class ObjectInfo:
    id: int
    name: str
    image_paths: tuple[Path, ...]
    expressions: tuple[tuple[str, ...], ...]
    is_container: bool
    fold: str


class ObjectTable:
    """The objects of the dataset, indexed by name and by id."""

    def __init__(self, objects: list[ObjectInfo], root: Path) -> None:
        self.root = root
        self._objects = sorted(objects, key=lambda o: o.id)
        self._by_name = {o.name: o for o in self._objects}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self._objects)

    def __len__(self) -> int:
        return len(self._objects)

    def __iter__(self) -> Iterator[ObjectInfo]:
        return iter(self._objects)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def resolve(self, name: str) -> ObjectInfo:
        """The object called `name` (surrounding spaces ignored); unknown names list the closest."""
        found = self._by_name.get(name.strip())
        if found is None:
            raise UnknownObjectError(name, self.names)
        return found

    __getitem__ = resolve

    def in_fold(self, fold: str) -> list[ObjectInfo]:
        if fold not in FOLDS:
            raise ObjectError(f"unknown fold {fold!r}; folds are {', '.join(FOLDS)}")
        return [o for o in self._objects if o.fold == fold]
