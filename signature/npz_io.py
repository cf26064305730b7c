"""Safe NPZ reading against a schema: every field's type and shape checked in one place per format.

:func:`load_npz` opens the ZIP itself and reads each member's ``.npy`` header *before* loading
it, so that

* a file that is not a ZIP is "not an NPZ file" (a ``.npy`` renamed ``.npz`` is named as such),
  never numpy's pickle advice;
* an array of Python objects is refused without being unpickled (``allow_pickle`` is never on);
* a header that declares more data than the member holds (10¹² samples in a few bytes) is
  "truncated or corrupt", and an array over the byte limit
  (:func:`trajsig.signature.limits.max_bytes`) is refused, both before anything is allocated;
* a field of the wrong kind or shape (``format_version`` an array, a complex channel, ``xyz``
  not N×3) is an error naming the file and the field.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from trajsig.signature.errors import FileFormatError
from trajsig.signature.limits import check_bytes, regular_file

_KIND_WORDS = {"f": "real numbers", "i": "integers", "u": "integers", "b": "booleans", "U": "text"}


@dataclass(frozen=True)
class Field:
    """What one NPZ field must be.

    Attributes:
        kinds: allowed numpy dtype kinds (``f`` float, ``i``/``u`` integer, ``b`` bool, ``U`` text).
        ndim: required number of dimensions (None = any).
        shape: required shape, ``None`` entries free (None = only ``ndim`` is checked).
        what: words for messages ("an integer", "a 1-D array of real numbers").
    """

    kinds: str
    ndim: int | None
    shape: tuple[int | None, ...] | None = None
    what: str = ""

    def check(self, source: str, key: str, dtype: np.dtype, shape: tuple[int, ...]) -> None:
        ok = dtype.kind in self.kinds and (self.ndim is None or len(shape) == self.ndim)
        if ok and self.shape is not None:
            ok = len(shape) == len(self.shape) and all(w is None or w == s
                                                       for w, s in zip(self.shape, shape, strict=True))
        if not ok:
            kind = _KIND_WORDS.get(dtype.kind, f"dtype {dtype.str}")
            raise FileFormatError(f"{source}: field {key!r} must be {self.what}, got {kind} of shape "
                                  f"{tuple(shape)}")


def real_vector() -> Field:
    """A 1-D array of real numbers (float, int or bool)."""
    return Field("fiub", 1, what="a 1-D array of real numbers")


def real_array(ndim: int | None = None, cols: int | None = None,
               shape: tuple[int | None, ...] | None = None) -> Field:
    """A real array with ``ndim`` dimensions (and ``cols`` columns), or of exactly ``shape``."""
    if shape is None and cols is not None:
        shape = (None, cols)
    if shape is not None:
        ndim = len(shape)
        what = "a real array of shape " + "x".join("N" if s is None else str(s) for s in shape)
    else:
        what = "a real array" if ndim is None else f"a {ndim}-D real array"
    return Field("fiub", ndim, shape, what)


def int_scalar() -> Field:
    """One integer (a 0-D array)."""
    return Field("iu", 0, what="one integer")


def text_scalar() -> Field:
    """One text string (a 0-D unicode array)."""
    return Field("U", 0, what="one text string")


def any_plain() -> Field:
    """Any plain (non-object) array: numbers, booleans or text of any shape."""
    return Field("fiubU", None, what="a plain array")


@dataclass(frozen=True)
class NpzSchema:
    """The fields of one NPZ format: ``required`` and ``optional`` by name, ``prefixes`` for
    families (``col_*``, ``flag_*``); other members are ignored without being loaded."""

    what: str
    required: Mapping[str, Field]
    optional: Mapping[str, Field] = field(default_factory=dict)
    prefixes: Mapping[str, Field] = field(default_factory=dict)

    def field_of(self, key: str) -> Field | None:
        if key in self.required:
            return self.required[key]
        if key in self.optional:
            return self.optional[key]
        for pre, f in self.prefixes.items():
            if key.startswith(pre):
                return f
        return None


def _header(fh: object, source: str, key: str) -> tuple[tuple[int, ...], np.dtype]:
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, _fortran, dtype = fmt.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _fortran, dtype = fmt.read_array_header_2_0(fh)
        else:
            shape, _fortran, dtype = fmt._read_array_header(fh, version)  # 3.0: utf-8 field names
    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as e:
        raise FileFormatError(f"{source}: field {key!r} has no valid .npy header ({type(e).__name__})") \
            from None
    return tuple(int(s) for s in shape), dtype


def load_npz(path: str | os.PathLike[str], schema: NpzSchema) -> dict[str, np.ndarray]:
    """The fields of ``schema`` found in the NPZ ``path``, each checked (see the module docstring).

    Raises :class:`FileFormatError` (one line, naming the file and field) for anything else.
    """
    p = regular_file(path, "file")
    src = str(p)
    if not zipfile.is_zipfile(p):
        try:
            with open(p, "rb") as fh:
                magic = fh.read(6)
        except OSError as e:
            raise FileFormatError(f"{src}: cannot read: {e.strerror}") from None
        if magic == b"\x93NUMPY":
            raise FileFormatError(f"{src}: a single .npy array, not an NPZ file (expected a {schema.what})")
        raise FileFormatError(f"{src}: not an NPZ file (expected a {schema.what})")
    out: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(p) as zf:
            for info in zf.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                key = info.filename[:-4]
                fld = schema.field_of(key)
                if fld is None:
                    continue
                with zf.open(info) as fh:
                    shape, dtype = _header(fh, src, key)
                    if dtype.hasobject:
                        raise FileFormatError(f"{src}: field {key!r} holds Python objects (pickled data); "
                                              f"refusing to load it")
                    fld.check(src, key, dtype, shape)
                    declared = math.prod(shape) * dtype.itemsize
                    if declared != info.file_size - fh.tell():
                        raise FileFormatError(f"{src}: field {key!r} is truncated or corrupt (its header "
                                              f"declares shape {shape})")
                    check_bytes(declared, f"{src}: field {key!r}")
                with zf.open(info) as fh:
                    out[key] = np.lib.format.read_array(fh, allow_pickle=False)
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError) as e:
        raise FileFormatError(f"{src}: corrupt NPZ file ({type(e).__name__})") from None
    missing = sorted(set(schema.required) - set(out))
    if missing:
        raise FileFormatError(f"{src}: not a {schema.what} (missing {','.join(missing)})")
    return out


def scalar(z: Mapping[str, np.ndarray], key: str, default: object) -> object:
    """The Python value of a 0-D field (already schema-checked), or ``default`` when absent."""
    return z[key].item() if key in z else default
