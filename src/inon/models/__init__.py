"""Models: object data, egocentric, their fusion, and the baselines."""

from inon.models.object_data import ObjectDataClassifier, ObjectPairEncoder

__all__ = ["ObjectDataClassifier", "ObjectPairEncoder"]
