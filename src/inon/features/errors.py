"""Errors of the features stage."""

from inon.errors import InonError


class FeatureError(InonError):
    """An input that cannot be encoded (an image that does not decode, a bad word-vector file)."""
