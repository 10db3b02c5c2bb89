"""Cable point files (``.npy``, ``.csv``, ``.json``) and the check every cable's points pass.

Every reader checks the file's size, shape, dtype and finiteness before it allocates the
points, so a file that lies about its size (an ``.npy`` header claiming 10^12 points) is
refused from its header, and every failure, an OS error on the path included, is an
:class:`~polyroute.errors.EncodingError` naming the file and what would be valid.
"""

from __future__ import annotations

import errno
import io
import math
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.lib import format as npy_format

from polyroute import bounded_json
from polyroute.errors import EncodingError

#: Largest number of points a cable may have (a cable detector delivers far fewer); at 24 bytes
#: a point that is 48 MB of float64.
MAX_POINTS = 2_000_000
#: Largest cable file read [bytes]: 2 million CSV rows of 3 numbers with 20 digits each fit.
MAX_FILE_BYTES = 256 * 2**20
#: Suffixes :func:`read_cable` reads.
CABLE_SUFFIXES = (".npy", ".csv", ".json")

_NUMBER = re.compile(
    r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I | re.ASCII
)
_LIMITS = (
    f"at most {MAX_POINTS:,} points (cable_files.MAX_POINTS) in a file of at most "
    f"{MAX_FILE_BYTES // 2**20} MiB (cable_files.MAX_FILE_BYTES); raise them there if a cable "
    f"really needs more"
)


def read_cable(path: str | os.PathLike[str]) -> np.ndarray:
    """Read cable points, an (N, 3) float array in metres, from ``.npy``, ``.csv`` or ``.json``.

    CSV: ``x,y,z`` rows, ``#`` comments, an optional header row. JSON: a list of ``[x, y, z]``
    or ``{"points": [...]}``. NPY: a 2-D (N, 3) array of floats or integers.

    Raises:
        EncodingError: the path cannot be read (missing, a directory, too long, no
            permission), the type is unknown, or the contents are malformed, not finite or
            beyond :data:`MAX_POINTS` / :data:`MAX_FILE_BYTES`.
    """
    if not isinstance(path, str | os.PathLike):
        raise EncodingError(
            f"a cable file is a path (str or os.PathLike), got {type(path).__name__} {path!r:.60}"
        )
    try:
        path = Path(path)
    except TypeError as exc:  # an os.PathLike that returns bytes
        raise EncodingError(f"cable file {path!r:.60} is not a valid path: {exc}") from None
    name = str(path)
    suffix = path.suffix.lower()
    if suffix not in CABLE_SUFFIXES:
        raise EncodingError(
            f"cable file {path.name!r} has an unknown type; valid: {', '.join(CABLE_SUFFIXES)}"
        )
    size = _file_size(path)
    if size > MAX_FILE_BYTES:
        raise EncodingError(f"cable file {name!r} holds {size:,} bytes; valid: {_LIMITS}")
    try:
        with open(path, "rb") as handle:
            if suffix == ".npy":
                points = _read_npy(handle, size, name)
            else:
                text = _decode(handle.read(), name)
                points = _csv_points(text, name) if suffix == ".csv" else _json_points(text, name)
    except OSError as exc:
        raise EncodingError(f"cannot read cable file {name!r}: {_os_reason(exc)}") from None
    return validate_points(points, name=name)


def validate_points(points: object, *, name: str = "cable") -> np.ndarray:
    """Check that ``points`` is a finite (N, 3) array of numbers, 2 <= N <= MAX_POINTS.

    Booleans, strings, complex numbers and objects are refused, as are numbers too large for
    a float. Returns the points as a C-contiguous float64 array (no copy if they are one).
    """
    if isinstance(points, np.ndarray):
        _check_shape(points.shape, name)
        _check_dtype(points.dtype, name)
        array = np.ascontiguousarray(points, dtype=float)
    else:
        try:
            raw = np.asarray(points)
        except (ValueError, TypeError, OverflowError, RecursionError) as exc:
            raise EncodingError(
                f"{name}: points must be an (N, 3) array of numbers: {exc}"
            ) from None
        _check_shape(raw.shape, name)
        _check_dtype(raw.dtype, name)
        if raw.dtype.kind != "b" and _holds_bool(points):
            raise EncodingError(f"{name}: a coordinate is a boolean; valid: numbers in metres")
        array = np.ascontiguousarray(raw, dtype=float)
    finite = np.isfinite(array).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        raise EncodingError(
            f"{name}: point {k} is not finite ({array[k].tolist()}); "
            f"all coordinates must be finite numbers in metres"
        )
    return array


def _check_shape(shape: tuple[int, ...], name: str) -> None:
    if len(shape) != 2 or shape[1] != 3:
        raise EncodingError(f"{name}: points must have shape (N, 3), got {shape}")
    if shape[0] < 2:
        raise EncodingError(f"{name}: a cable needs at least 2 points, got {shape[0]}")
    if shape[0] > MAX_POINTS:
        raise EncodingError(f"{name}: {shape[0]:,} points exceed the limit; valid: {_LIMITS}")


def _check_dtype(dtype: np.dtype, name: str) -> None:
    if dtype.kind not in "fiu" or dtype.fields is not None or dtype.shape != ():
        raise EncodingError(
            f"{name}: points of type {dtype} are not numbers; valid: an (N, 3) array of floats "
            f"or integers (metres)"
        )


def _holds_bool(points: object) -> bool:
    """Whether a nested list or tuple of rows holds a boolean (numpy would read it as 1.0)."""
    if not isinstance(points, list | tuple):
        return False
    return any(
        type(v) is bool or type(v) is np.bool_
        for row in points
        if isinstance(row, list | tuple)
        for v in row
    )


def _file_size(path: Path) -> int:
    """Size of the regular file at ``path`` [bytes]; an :class:`EncodingError` if there is none."""
    try:
        info = path.stat()
    except ValueError as exc:  # an embedded NUL byte
        raise EncodingError(f"cable file {str(path)!r} is not a valid path: {exc}") from None
    except OSError as exc:
        raise EncodingError(f"cannot read cable file {str(path)!r}: {_os_reason(exc)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise EncodingError(f"cable file {str(path)!r} is a directory, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise EncodingError(f"cable file {str(path)!r} is not a regular file")
    return info.st_size


def _os_reason(exc: OSError) -> str:
    if exc.errno == errno.ENOENT:
        return "it does not exist"
    if exc.errno == errno.ENAMETOOLONG:
        return "the name is too long for the file system"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.EISDIR:
        return "it is a directory, not a file"
    return exc.strerror or str(exc)


def _decode(data: bytes, name: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise EncodingError(f"cable file {name!r} is not UTF-8 text: {exc}") from None


def _read_npy(handle: BinaryIO, size: int, name: str) -> np.ndarray:
    """The array of an ``.npy`` file, its header checked before the data is read."""
    try:
        version = npy_format.read_magic(handle)
        if version == (1, 0):
            shape, fortran, dtype = npy_format.read_array_header_1_0(handle)
        elif version == (2, 0):
            shape, fortran, dtype = npy_format.read_array_header_2_0(handle)
        else:
            raise EncodingError(
                f"cable file {name!r} is .npy format version {version}; valid: 1.0 or 2.0 "
                f"(what numpy.save writes for a float array)"
            )
    except EncodingError:
        raise
    except Exception as exc:  # numpy parses the header with ast and tokenize: many types
        raise EncodingError(f"cable file {name!r} has no valid .npy header: {exc}") from None
    _check_shape(tuple(shape), name)
    _check_dtype(dtype, name)
    nbytes = math.prod(shape) * dtype.itemsize
    data = handle.read(nbytes)
    if len(data) < nbytes:
        raise EncodingError(
            f"cable file {name!r} is truncated: its header promises {shape} {dtype} values "
            f"({nbytes:,} bytes) but {size:,} bytes hold only {len(data):,} after the header"
        )
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")


def _csv_points(text: str, name: str) -> list[list[float]]:
    """The rows of a CSV cable; each line is split into at most 4 fields (a long one is cheap)."""
    points: list[list[float]] = []
    first = True
    for number, line in enumerate(_lines(text, name), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        values = [v.strip() for v in line.split(",", 3)]
        numeric = len(values) == 3 and all(_NUMBER.fullmatch(v) for v in values)
        if first and not numeric and len(values) == 3:
            first = False
            continue  # a header row: 3 fields, not all numbers
        first = False
        if not numeric:
            shown = line if len(line) <= 80 else line[:77] + "..."
            raise EncodingError(
                f"{name}: line {number} {shown!r} is not a row of 3 numbers; valid: x,y,z in "
                f"metres, e.g. 0.1,-0.02,0.003"
            )
        if len(points) == MAX_POINTS:
            raise EncodingError(f"{name}: more than {MAX_POINTS:,} rows; valid: {_LIMITS}")
        points.append([float(v) for v in values])
    return points


def _lines(text: str, name: str) -> Iterator[str]:
    """The lines of ``text``, split at LF, CR and CRLF, one at a time.

    Refused up front: more lines than :data:`MAX_POINTS` rows and a few comments need.
    """
    lines = text.count("\n") + text.count("\r") - text.count("\r\n")
    if lines > MAX_POINTS + 10_000:
        raise EncodingError(
            f"{name}: {lines:,} lines, more than {MAX_POINTS:,} rows need; valid: {_LIMITS}"
        )
    for line in io.StringIO(text, newline=None):
        yield line.rstrip("\n")


def _json_points(text: str, name: str) -> list[Any]:
    # Refused before parsing: more values than MAX_POINTS points hold (~80 bytes of Python
    # objects each, a 256 MiB file of them would need gigabytes).
    if text.count(",") > 3 * MAX_POINTS + 10_000:
        raise EncodingError(
            f"{name}: {text.count(','):,} JSON values, more than {MAX_POINTS:,} points of "
            f"[x, y, z] hold; valid: {_LIMITS}"
        )
    data = bounded_json.loads(text, what=name, error=EncodingError, max_depth=8)
    if isinstance(data, dict):
        if "points" not in data:
            raise EncodingError(
                f"{name}: a JSON object must hold the points under 'points'; got keys "
                f"{sorted(data)[:10]}"
            )
        data = data["points"]
    if not isinstance(data, list):
        raise EncodingError(
            f"{name}: the points must be a JSON array of [x, y, z] arrays, got "
            f"{type(data).__name__}"
        )
    if len(data) > MAX_POINTS:
        raise EncodingError(f"{name}: {len(data):,} points exceed the limit; valid: {_LIMITS}")
    for k, row in enumerate(data):
        if (
            not isinstance(row, list)
            or len(row) != 3
            or not all(type(v) is float or type(v) is int for v in row)
        ):
            shown = repr(row) if len(repr(row)) <= 80 else repr(row)[:77] + "..."
            raise EncodingError(
                f"{name}: point {k} = {shown} is not [x, y, z] of 3 numbers (metres)"
            )
    return data
