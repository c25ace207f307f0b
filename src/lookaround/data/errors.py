"""The data package's exception type."""

from lookaround.errors import InputError


class DataError(InputError):
    """A dataset file is missing, corrupt or inconsistent; the message names the file."""


class ScanIndexError(DataError, IndexError):
    """A scan index outside a sequence (an IndexError too, as sequence indexing expects)."""
