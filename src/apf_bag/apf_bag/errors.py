"""Errors of the bag tools: each says what is wrong and, where it can, what to do about it."""
from __future__ import annotations


class BagError(Exception):
    """Base of every error the bag tools report as one line (exit status 1, no traceback)."""


class MissingMetadataError(BagError):
    """The bag directory has no metadata.yaml and no storage file to rebuild it from."""


class BadMetadataError(BagError):
    """metadata.yaml (or the copy a storage file embeds) is not a valid rosbag2 document."""


class TruncatedBagError(BagError):
    """A storage file of the bag is cut short or corrupt (recorder killed, copy interrupted)."""


class UnknownTypeError(BagError):
    """A message type is neither in the built-in Jazzy typestore nor installed (ament index)."""


class InvalidArgumentError(BagError):
    """A command-line argument is malformed (bad remap, negative rate, ...)."""


class IncompletePlaybackError(BagError):
    """``play`` published fewer messages than the selection holds."""
