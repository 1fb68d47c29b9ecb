"""The exceptions photoruler raises on purpose, all under one base.

Each error carries an ``exit_code`` so that every face (CLI, batch) maps it the same way:
2 usage/configuration, 3 no usable marker, 4 unreadable input, 5 nothing measurable, 6 an
output that could not be written.
"""

from __future__ import annotations


class PhotorulerError(Exception):
    """Base of every error photoruler raises on purpose."""

    exit_code: int = 1
    category: str = "error"


class ConfigError(PhotorulerError, ValueError):
    """A parameter is out of range or inconsistent (a usage error)."""

    exit_code = 2
    category = "usage"


class ImageReadError(PhotorulerError, OSError):
    """The file is missing, unreadable, truncated, too large or not an image."""

    exit_code = 4
    category = "unreadable"


class MarkerNotFoundError(PhotorulerError):
    """No marker of the requested dictionary (or id) was found."""

    exit_code = 3
    category = "no-marker"


class CalibrationError(PhotorulerError):
    """Markers were found but define no usable plane, or a camera profile does not fit."""

    exit_code = 3
    category = "calibration"


class OutputExistsError(PhotorulerError):
    """An output file exists and ``--force`` was not given."""

    exit_code = 2
    category = "usage"


class OutputWriteError(PhotorulerError):
    """An output file could not be written (no permission, a read-only folder, disk full)."""

    exit_code = 6
    category = "unwritable"


# the measurement's warning for an empty sheet (the command line ends with it as an error)
NO_OBJECT_WARNING = "no object found on the sheet"


class NoObjectError(PhotorulerError):
    """The plane was found but no object lies on it."""

    exit_code = 5
    category = "no-object"
