"""The errors of reading, writing and repairing bags; each message is one line that says why."""

from __future__ import annotations


class BagError(RuntimeError):
    """A bag cannot be read or analysed: missing, empty, truncated, foreign, or a bad option for it."""


class RepairError(BagError):
    """Nothing can be recovered from a bag."""


class RecordingError(RuntimeError):
    """A bag cannot be created or written."""
