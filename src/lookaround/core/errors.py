"""Exception types shared by every stage; the CLI turns them into one-line messages."""


class LookaroundError(Exception):
    """Base class of the errors lookaround raises on purpose."""


class InputError(LookaroundError, ValueError):
    """Bad input: wrong shape, NaN, missing or corrupt file. The message names the culprit."""


class WriteError(LookaroundError, OSError):
    """An output cannot be written (no space left, a file-size limit); the message names
    the file."""


class DataError(InputError):
    """A dataset file is missing, corrupt or inconsistent; the message names the file."""


class ScanIndexError(DataError, IndexError):
    """A scan index outside a sequence (an IndexError too, as sequence indexing expects)."""
