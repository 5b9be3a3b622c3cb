"""``save`` and ``load``: write and read wfc3gwcs objects as validated ASDF files.

A file holds one object under a key of the ASDF tree that says what it is:

* ``solution``: a :class:`~wfc3gwcs.solution.Solution` (tag ``solution-1.0.0``);
* ``wcs``: a :class:`gwcs.wcs.WCS` (gwcs's own tag, as gwcs and jwst write it);
* ``model``: any ``astropy.modeling`` model, e.g. :func:`wfc3gwcs.distortion_model`.

Next to a WCS (or a mapping of WCSs), the key ``wfc3gwcs_meta`` holds each WCS's
``wcs.wfc3gwcs_meta`` as plain YAML (filter, chip, shape, LTV, pointing, pointing fit,
solution provenance, alignment record), a dict for one WCS or ``{label: dict}`` for a
mapping; :func:`load` puts it back on the loaded WCS(s).

Writes are atomic (:func:`wfc3gwcs._atomic.atomic_write`): the file is written to a
temporary file in the target's directory, fsynced and moved into place, so a failure never
leaves a partial file behind, neither at the target nor as a temporary (the temporary files
of a writer killed outright are removed by the next save of the same file).
Reads validate the tree against every schema (asdf 6 does not by default), turn
conversion failures into errors, and refuse tags this version of wfc3gwcs does not know.
"""

from __future__ import annotations

import mmap
import os
import struct
import warnings
from pathlib import Path
from typing import Any

import asdf
import numpy as np
import yaml
from asdf import constants
from asdf.exceptions import AsdfConversionWarning, ValidationError
from asdf.tagged import Tagged

from .._atomic import atomic_write
from ..errors import FileFormatError
from ._tree import key_for, nodes, plain_meta
from .extension import TAG_URI_PREFIX

__all__ = ["KEYS", "META_KEY", "FileFormatError", "load", "save", "wcs_metadata"]

#: Tree keys, one per kind of object, in the order :func:`load` looks for them.
KEYS: tuple[str, ...] = ("solution", "wcs", "model")

#: Tree key of the WCSs' ``wfc3gwcs_meta`` (plain metadata next to the object).
META_KEY: str = "wfc3gwcs_meta"


def save(obj: Any, path: str | os.PathLike[str], *, overwrite: bool = False,
         portable: bool = False) -> Path:
    """Write ``obj`` to the ASDF file ``path``, atomically.

    Parameters
    ----------
    obj : Solution, gwcs.WCS or astropy.modeling.Model
        The object, or a mapping of WCSs or of models (e.g. ``ExposureWCS.wcs``). Model
        inputs keep their own pixel convention (``distortion_model`` takes astropy pixels,
        centre of first pixel at 0, and returns the meta frame in the paper's convention,
        centre of pixel (1, 1) at (0.5, 0.5)); nothing is converted.
    path : str or path-like
        Target file. Its directory must exist.
    overwrite : bool
        Replace an existing file (default False: raise ``FileExistsError``).
    portable : bool
        Write standard transform tags only (:mod:`wfc3gwcs.asdf.portable`), so asdf,
        asdf-astropy and gwcs without wfc3gwcs can evaluate the file: the look-up table as
        ``Tabular2D`` zones, step inverses of standard models (accurate beyond 1 px of a
        lithographic line; the measured error is recorded under ``wfc3gwcs_portable``). A
        Solution is written as its model chain, its numbers and provenance as plain
        metadata. :func:`load` restores the exact models (and an equal Solution).
        Default False: the package's own tags and exact inverses.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    FileExistsError
        If ``path`` exists and ``overwrite`` is False.
    TypeError, ValueError, asdf.exceptions.ValidationError
        If ``obj`` cannot be serialised (e.g. a table with NaN values); no file is left
        behind.
    """
    if portable:
        from .portable_write import portable_tree

        tree = portable_tree(obj)
    else:
        tree = {key_for(obj): obj}
    meta = wcs_metadata(obj)
    if meta is not None:
        tree[META_KEY] = meta
    return atomic_write(path, lambda stream: asdf.AsdfFile(tree).write_to(stream),
                        overwrite=overwrite,
                        hint="pass overwrite=True (command line: --overwrite)")


def wcs_metadata(obj: Any) -> dict[str, Any] | None:
    """The ``wfc3gwcs_meta`` of a WCS (or ``{label: ...}`` of a mapping of WCSs) as plain
    YAML values, what :func:`save` writes under :data:`META_KEY`; None if there is none."""
    from gwcs import WCS

    if isinstance(obj, WCS):
        meta = getattr(obj, META_KEY, None)
        return None if meta is None else plain_meta(meta)
    if isinstance(obj, dict):
        found = {str(k): plain_meta(getattr(v, META_KEY)) for k, v in obj.items()
                 if isinstance(v, WCS) and getattr(v, META_KEY, None) is not None}
        return found or None
    return None


def _put_metadata(obj: Any, meta: Any, path: Path) -> Any:
    """Set the ``wfc3gwcs_meta`` read from the file on the loaded WCS(s) of ``obj``."""
    from gwcs import WCS

    if meta is None:
        return obj
    where = f"{path}: {META_KEY}"
    if not isinstance(meta, dict):
        raise FileFormatError(f"{where} must be a mapping, got {type(meta).__name__}")
    if isinstance(obj, WCS):
        setattr(obj, META_KEY, meta)
        return obj
    if not isinstance(obj, dict):
        raise FileFormatError(f"{where} is only for WCSs; the file holds a"
                              f" {type(obj).__name__}")
    for label, value in meta.items():
        if not isinstance(obj.get(label), WCS) or not isinstance(value, dict):
            raise FileFormatError(f"{where}: entry {label!r} is not a mapping for one of the"
                                  f" file's WCSs {sorted(obj)}")
        setattr(obj[label], META_KEY, value)
    return obj


def _unknown_tags(tree: Any) -> list[str]:
    """The tags of nodes asdf left unconverted (no converter for that tag)."""
    return [node._tag for node in nodes(tree) if isinstance(node, Tagged)]


def _unrecognised(caught: list[warnings.WarningMessage]) -> list[str]:
    """Tags asdf warned it does not recognise (``"<tag> is not recognized, ..."``)."""
    marker = " is not recognized"
    return [str(w.message).split(marker)[0] for w in caught
            if issubclass(w.category, AsdfConversionWarning) and marker in str(w.message)]


def _supported_tags() -> list[str]:
    manager = asdf.AsdfFile().extension_manager
    return sorted(
        tag.tag_uri
        for ext in manager.extensions
        for tag in ext.tags
        if tag.tag_uri.startswith(TAG_URI_PREFIX)
    )


def _explain_tag(tag: str) -> str:
    if tag.startswith(TAG_URI_PREFIX):
        return (f"unsupported tag {tag!r}: this wfc3gwcs reads {_supported_tags()};"
                " the file was probably written by a newer version")
    return f"unknown tag {tag!r}: no installed asdf extension handles it"


#: Block header after the 6-byte boilerplate (magic, header size), ASDF standard 1.6:
#: flags, compression, allocated, used and data sizes, MD5 checksum (big-endian).
_BLOCK_HEADER = struct.Struct(">I4sQQQ16s")


def check_blocks(path: str | os.PathLike[str]) -> int:
    """Check the binary blocks of the ASDF file ``path`` against its size; return their count.

    Every block must lie inside the file (``allocated_size`` and ``used_size`` within what
    is left, ``used_size <= allocated_size``, ``data_size == used_size`` when
    uncompressed), so a corrupted or truncated file is refused before anything is read
    into memory (asdf would otherwise try to allocate what a broken header claims).

    Raises
    ------
    FileFormatError
        Naming the block, what it claims and what the file holds.
    """
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        raise FileFormatError(f"{path}: the file is empty, not an ASDF file")
    with open(path, "rb") as stream, mmap.mmap(stream.fileno(), 0,
                                               access=mmap.ACCESS_READ) as data:
        # The YAML tree is UTF-8 text, which never holds the byte 0xd3 followed by ASCII,
        # so the first magic is the first block.
        offset = data.find(constants.BLOCK_MAGIC)
        count = 0
        boiler = constants.BLOCK_HEADER_BOILERPLATE_SIZE
        while offset >= 0 and data[offset:offset + 4] == constants.BLOCK_MAGIC:
            where = f"binary block {count} (at byte {offset})"
            if offset + boiler > size:
                raise FileFormatError(f"{path}: {where} is cut off: the file is truncated")
            (header_size,) = struct.unpack(">H", data[offset + 4:offset + boiler])
            start = offset + boiler + header_size
            if header_size < _BLOCK_HEADER.size or start > size:
                raise FileFormatError(f"{path}: {where} has a header of {header_size} bytes"
                                      f" (needs {_BLOCK_HEADER.size}) or is cut off: the file"
                                      " is truncated or corrupted")
            flags, compression, allocated, used, data_size, _ = _BLOCK_HEADER.unpack(
                data[offset + boiler:offset + boiler + _BLOCK_HEADER.size])
            left = size - start
            streamed = bool(flags & constants.BLOCK_FLAG_STREAMED)
            if not streamed:
                if used > allocated or allocated > left:
                    raise FileFormatError(
                        f"{path}: {where} claims {max(used, allocated)} bytes but only {left}"
                        " bytes follow its header: the file is truncated or corrupted")
                if compression == b"\0\0\0\0" and data_size != used:
                    raise FileFormatError(
                        f"{path}: {where} claims {data_size} bytes of data but holds {used}"
                        " (uncompressed): the file is corrupted")
            count += 1
            if streamed:
                break
            offset = start + allocated
    return count


def load(path: str | os.PathLike[str]) -> Any:
    """Read the object stored by :func:`save` (or another tool) in the ASDF file ``path``.

    The tree is validated against its schemas; a node that fails a schema, fails the
    checks a schema cannot express (monotonic boundaries, table shapes, finite values) or
    has a tag no installed extension knows raises :class:`FileFormatError` naming the
    problem and where it is.

    Parameters
    ----------
    path : str or path-like
        An ASDF file with exactly one of the keys ``solution``, ``wcs``, ``model``.

    Returns
    -------
    Solution, gwcs.WCS or astropy.modeling.Model
        The object, with its arrays loaded into memory (the file is closed). A key may
        also hold a mapping or list of such objects (``wfc3gwcs attach`` writes
        ``wcs: {"SCI,1": ..., "SCI,2": ...}``); it is returned as such. A WCS gets its
        ``wfc3gwcs_meta`` back from the file's ``wfc3gwcs_meta`` key, if any. A Solution
        saved with ``portable=True`` comes back as an equal Solution.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    with warnings.catch_warnings(record=True) as caught, asdf.config_context() as config:
        warnings.simplefilter("always")
        config.validate_on_read = True
        config.warn_on_failed_conversion = False
        config.lazy_tree = False
        blocks = check_blocks(path)
        try:
            with asdf.open(path, lazy_load=False, memmap=False,
                           validate_checksums=True) as af:
                tree = dict(af.tree)
        except yaml.YAMLError as exc:
            raise FileFormatError(f"{path}: the ASDF tree is not valid YAML: {exc}") from exc
        except IndexError as exc:
            raise FileFormatError(f"{path}: the tree refers to a binary block the file does"
                                  f" not hold (it holds {blocks}): the file is truncated"
                                  ) from exc
        except ValidationError as exc:
            where = "/".join(str(p) for p in exc.absolute_path) or "(root)"
            tag = getattr(exc.instance, "_tag", None)
            if isinstance(tag, str) and tag not in _supported_tags() and (
                    tag.startswith(TAG_URI_PREFIX)):
                raise FileFormatError(f"{path}: {_explain_tag(tag)} (at {where})") from exc
            raise FileFormatError(f"{path}: schema validation failed at {where}:"
                                  f" {exc.message}") from exc
        except ValueError as exc:
            if "checksum" in str(exc):
                raise FileFormatError(f"{path}: a binary block does not match its checksum"
                                      f" (the data were changed or damaged): {exc}") from exc
            raise _conversion_error(path, caught, exc) from exc
        except (TypeError, KeyError) as exc:
            raise _conversion_error(path, caught, exc) from exc
        except (MemoryError, OverflowError) as exc:
            raise FileFormatError(f"{path}: a size in the file is impossibly large ({exc}):"
                                  " the file is corrupted") from exc
    unknown = _unrecognised(caught) + _unknown_tags(tree)
    if unknown:
        raise FileFormatError(f"{path}: {_explain_tag(unknown[0])}")
    for w in caught:
        if issubclass(w.category, AsdfConversionWarning):
            raise FileFormatError(f"{path}: {w.message}")
    for w in caught:  # anything else (e.g. a missing optional extension) is passed on
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    keys = [k for k in KEYS if k in tree]
    if len(keys) != 1:
        raise FileFormatError(
            f"{path}: expected exactly one of the keys {list(KEYS)} in the ASDF tree, found"
            f" {keys or 'none'} (keys: {sorted(k for k in tree if k != 'asdf_library')})"
        )
    check_inverse_tables(tree[keys[0]], path)
    from .portable_form import PORTABLE_KEY
    from .portable_read import portable_solution, restore_exact
    from .restore_tree import fast_path

    obj = restore_exact(tree[keys[0]])  # a portable file's exact models (no-op otherwise)
    if keys[0] == "model" and PORTABLE_KEY in tree:  # a Solution written portably
        try:
            solution = portable_solution(obj, tree[PORTABLE_KEY])
        except (ValueError, TypeError, KeyError) as exc:
            raise FileFormatError(f"{path}: {PORTABLE_KEY}: {exc}") from exc
        if solution is not None:
            return solution
    return _put_metadata(fast_path(obj), tree.get(META_KEY), path)


def _conversion_error(path: Path, caught: list[warnings.WarningMessage],
                      exc: Exception) -> FileFormatError:
    # A node with an unknown tag stays a raw dict, and its parent's converter then
    # fails: name the unknown tag, the cause, rather than the symptom.
    unknown = _unrecognised(caught)
    if unknown:
        return FileFormatError(f"{path}: {_explain_tag(unknown[0])} ({exc})")
    return FileFormatError(f"{path}: {exc}")


def _models_in(obj: Any):
    """Yield every astropy model in ``obj`` (a model, WCS, mapping or list of them), the
    members of compound models and their inverses included."""
    from astropy.modeling import Model
    from gwcs import WCS

    for node in nodes(obj):
        if isinstance(node, WCS):
            for step in node.pipeline:
                if step.transform is not None:
                    yield from _members(step.transform)
        elif isinstance(node, Model):
            yield from _members(node)


def _members(model: Any):
    """Yield ``model``, the members of a compound model and their inverses, at any depth."""
    from astropy.modeling import CompoundModel, Model

    if not isinstance(model, Model):  # e.g. the mapping on the right of ``fix_inputs``
        return
    yield model
    if isinstance(model, CompoundModel):
        yield from _members(model.left)
        yield from _members(model.right)
    if model._user_inverse is not None:
        yield from _members(model._user_inverse)


def check_inverse_tables(obj: Any, path: str | os.PathLike[str] = "") -> None:
    """Refuse a step inverse that does not invert its own forward step.

    A ``table_inverse`` solves ``x + T(x) = u`` with the table it names, a
    ``polynomial_inverse`` ``u + P(u) = xc`` with the polynomial it names; written by this
    package they are YAML aliases of the forward step's own models. A file whose inverse
    names another table or polynomial than its forward step's (a writer that changed one
    of them) would give positions that do not round-trip.

    Raises
    ------
    FileFormatError
        Naming the model and the largest difference, in pixels (tables) or the
        coefficients (polynomials).
    """
    from ..models.inverse import PolynomialInverse, TableInverse

    for model in _models_in(obj):
        inverse = model._user_inverse
        if not isinstance(inverse, (TableInverse, PolynomialInverse)):
            continue
        where = f"{path}: model {model.name!r}"
        forward = getattr(model, "right", None) if getattr(model, "op", None) == "+" else None
        if isinstance(inverse, TableInverse):
            table = inverse.table
            if forward is table:
                continue
            if forward is None or not hasattr(forward, "table_x") or table.grid != forward.grid:
                raise FileFormatError(f"{where}: its table_inverse does not invert a look-up"
                                      " table step with the same grid: the file is"
                                      " inconsistent")
            diff = max(float(np.max(np.abs(table.table_x - forward.table_x))),
                       float(np.max(np.abs(table.table_y - forward.table_y))))
            if diff != 0.0 or np.isnan(diff):
                raise FileFormatError(
                    f"{where}: the inverse's look-up table differs from the forward step's by"
                    f" up to {diff:.3g} px: the file is inconsistent (an inverse must invert"
                    " its own forward model)")
            continue
        if forward is inverse.polynomial:
            continue
        same = (forward is not None and forward.param_names == inverse.polynomial.param_names
                and np.array_equal(forward.parameters, inverse.polynomial.parameters))
        if not same:
            raise FileFormatError(
                f"{where}: the inverse's polynomial is not the forward step's: the file is"
                " inconsistent (an inverse must invert its own forward model)")
