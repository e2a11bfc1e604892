"""Where numba caches the project's compiled functions, and whether a module's are there.

numba looks for a cache folder in this order: ``NUMBA_CACHE_DIR`` (``numba.config.CACHE_DIR``),
the ``__pycache__`` beside the source when it is writable, then its user-wide cache folder
(``~/.cache/numba`` on Linux). An installed wheel in a read-only site-packages therefore
caches in the user folder: :func:`announce` says so once per process, and :func:`is_cached`
reads the index where numba writes it. :func:`cache_folder` follows numba's order and its
folder names (``<parent>_<sha1 of the source's folder>`` outside the source tree); the
tests compile a function in a read-only copy of the package to hold it to numba's.

Importing this module costs nothing; its functions import numba's configuration when called.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import tempfile
from pathlib import Path

__all__ = ["announce", "cache_folder", "is_cached"]

#: The package's folder, whose ``__pycache__`` folders numba uses when it can write them.
PACKAGE = Path(os.path.abspath(__file__)).parents[1]


def _writable(folder: Path) -> bool:
    # numba's own test (caching._CacheLocator.ensure_cache_path): create it, write a file
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _outside_tree(root: str, source: Path) -> Path:
    parent = source.parent
    return Path(root) / f"{parent.name}_{hashlib.sha1(str(parent).encode()).hexdigest()}"


def _candidates(source: Path) -> list[tuple[str, Path]]:
    from numba.core import config
    from numba.misc.appdirs import AppDirs

    found = [("the user's NUMBA_CACHE_DIR", _outside_tree(config.CACHE_DIR, source))
             ] if config.CACHE_DIR else []
    user = AppDirs(appname="numba", appauthor=False).user_cache_dir
    return [*found, ("the package folder", source.parent / "__pycache__"),
            ("the user cache folder", _outside_tree(user, source))]


def _locate(source: Path) -> tuple[str, Path] | None:
    source = Path(os.path.abspath(source))
    return next(((what, folder) for what, folder in _candidates(source) if _writable(folder)),
                None)


def cache_folder(source: str | Path) -> Path | None:
    """Return the folder numba caches the compiled functions of the module file ``source``
    in (the first writable of NUMBA_CACHE_DIR, its ``__pycache__``, the user cache
    folder), or None when none is writable (numba then cannot cache them)."""
    found = _locate(Path(source))
    return None if found is None else found[1]


@functools.cache
def announce() -> Path | None:
    """Return the project's cache folder (None: no writable one), saying on stderr, once per
    process, when it is not the package's own ``__pycache__`` that numba would use by
    default (a read-only install) or when nothing can be cached."""
    source = PACKAGE / "geometry" / "compiled.py"
    found = _locate(source)
    if found is None:
        sys.stderr.write(f"ltlplan: no writable folder for numba's cache ({source.parent} and "
                         "the user cache folder are read-only): compiling in every process\n")
        return None
    what, folder = found
    if what == "the user cache folder":
        sys.stderr.write(f"ltlplan: {PACKAGE} is read-only; numba caches the compiled "
                         f"functions in {folder.parent}\n")
    return folder


def _stamp_matches(index: Path, source: Path, digest: bytes) -> bool:
    # an index holds numba's version, then (source stamp, overloads): the stamp is the
    # file's SHA-256 since numba 0.68, (mtime, size) before
    try:
        with open(index, "rb") as fh:
            pickle.load(fh)
            stamp = pickle.loads(fh.read())[0]
    except Exception:  # noqa: BLE001 - numba's own files, read only for a hint
        return False
    if isinstance(stamp, tuple):
        st = source.stat()
        return stamp == (st.st_mtime, st.st_size)
    return stamp == digest


def is_cached(source: str | Path) -> bool:
    """True when numba's cache, where numba puts it for this process, holds compiled
    functions of the module file ``source`` for its current text (else the first call
    compiles). A cache that cannot be read counts as missing.

    >>> is_cached(PACKAGE / "exceptions.py")  # no compiled functions there
    False
    """
    source = Path(os.path.abspath(source))
    folder = cache_folder(source)
    if folder is None:
        return False
    digest = hashlib.sha256(source.read_bytes()).digest()
    tag = f"py{sys.version_info.major}{sys.version_info.minor}{getattr(sys, 'abiflags', '')}"
    return any(_stamp_matches(index, source, digest)
               for index in folder.glob(f"{source.stem}.*.{tag}.nbi"))
