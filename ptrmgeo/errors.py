"""The one exception type users see, with messages they can act on."""

from __future__ import annotations


class PtrmgeoError(Exception):
    """A problem with the user's input, parameters or files.

    The message names the file (where there is one) and the problem; the CLI
    prints it without a traceback.
    """


class ParameterError(PtrmgeoError, ValueError):
    """A parameter is out of range or inconsistent with another one."""


class InputError(PtrmgeoError):
    """A file or raster cannot be used: unreadable, corrupt, empty, wrong CRS, too small."""


def source_name(raster: object, default: str = "DEM") -> str:
    """What messages call a raster: its ``source`` attribute, else its name, else ``default``.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> source_name(xr.DataArray(np.zeros((2, 2)), attrs={"source": "a.tif"}))
    'a.tif'
    >>> source_name(xr.DataArray(np.zeros((2, 2)), name="elevation")), source_name(None)
    ('elevation', 'DEM')
    """
    attrs = getattr(raster, "attrs", None) or {}
    return str(attrs.get("source") or getattr(raster, "name", None) or default)


def in_file(path: object, problem: str) -> InputError:
    """Build an InputError whose message starts with the file's name."""
    return InputError(f"{path}: {problem}")


class OutOfScaleError(InputError):
    """A DEM or window does not fit the scale a model was calibrated at.

    Raised instead of upsampling a coarse DEM (or scoring a window too small to mean
    anything); batch scorers record it as ``status = "out_of_scale"`` with the message.
    """
