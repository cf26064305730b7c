"""Error types of the signature package.

Every error that bad *input* can cause derives from :class:`InputError` (a ``ValueError``), so
the command line can turn it into a one-line message and a non-zero exit.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: malformed file, too-short or NaN trajectory, invalid parameter."""


class FileFormatError(InputError):
    """A file that cannot be read as the format it claims to be."""


class TooShortError(InputError):
    """Fewer valid samples than an estimator or stage needs."""
