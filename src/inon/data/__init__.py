"""The paper's public data: manifest, fetch and verify, objects, folds and labelled pairs.

The object table's types (`ObjectInfo`, `ObjectTable`, `UnknownObjectError`) live in
`inon.objects`; this package names them too, as `load_objects` returns that table.
"""

from inon.data.cache import cache_dir, default_data_root
from inon.data.errors import DataError
from inon.data.fetch import FetchReport, fetch, verify
from inon.data.manifest import Manifest, load_manifest
from inon.data.objects import known_objects, load_objects
from inon.data.pairs import (
    AllPairs,
    HumanJudgement,
    LabelledPair,
    RobotPair,
    RobotPairs,
    load_all_pairs,
    load_human_judgements,
    load_robot_pairs,
)
from inon.objects.errors import UnknownObjectError
from inon.objects.table import ObjectInfo, ObjectTable

__all__ = [
    "AllPairs",
    "DataError",
    "FetchReport",
    "HumanJudgement",
    "LabelledPair",
    "Manifest",
    "ObjectInfo",
    "ObjectTable",
    "RobotPair",
    "RobotPairs",
    "UnknownObjectError",
    "cache_dir",
    "default_data_root",
    "fetch",
    "load_all_pairs",
    "load_human_judgements",
    "load_manifest",
    "load_objects",
    "load_robot_pairs",
    "known_objects",
    "verify",
]
