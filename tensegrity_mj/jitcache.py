"""Numba's on-disk cache, made to notice a change in any of the package's compiled kernels.

Numba keys a cached function on its own source file's contents (a SHA-256 of the file). A
compiled function also carries copies of the compiled functions it calls from other modules
(``stress`` calls ``trajectory``'s dense kernel, the Radau loop ``forces``' joint terms, and
``inline="always"`` copies their code outright), and those copies are not part of the key: after
an edit of the callee's file alone (a ``git pull`` that changes one module, a developer's edit),
the next process loads the caller with the callee's old code. That ran old numbers without a
word, or crashed a process in Numba's runtime ("NRT_adapt_ndarray_to_python: descr is NULL").

So every cached function of the package is keyed on its own file and on one digest of every
package module that defines compiled code (a module whose text contains ``njit`` or
``@intrinsic``): a change to any of them recompiles all of the package's kernels on their next
use (20-45 s on a 2-core machine), and nothing stale is ever loaded. Functions outside the
package keep Numba's own key.

How: :func:`install` wraps Numba's source-file locator's ``get_source_stamp`` (the stamp Numba
stores in each index and compares on load; a private API of numba 0.68, pinned in
constraints.txt: ``tests/test_jitcache.py`` checks the wrapper is in place and the stamp
changes with a kernel module). Every module that defines cached kernels imports this module
before its first ``@njit(cache=True)``: Numba reads the stamp when the decorator runs.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(__file__).resolve().parent
"""The package's folder: a cached function whose source lies under it gets the package stamp."""


@functools.lru_cache(maxsize=1)
def kernel_sources_digest() -> bytes:
    """SHA-256 over the relative path and the text of every package module that defines compiled
    code, in path order (once per process: about 3 ms)."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text or b"@intrinsic" in text:
            digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0")
            digest.update(text)
    return digest.digest()


_NUMBA_STAMP = caching._SourceFileBackedLocatorMixin.get_source_stamp


def _package_stamp(self):
    """Numba's stamp of the function's own file, and for the package's functions also
    :func:`kernel_sources_digest`."""
    own = _NUMBA_STAMP(self)
    if Path(self._py_file).resolve().is_relative_to(PACKAGE_DIR):
        return (own, kernel_sources_digest())
    return own


def install() -> None:
    """Put :func:`_package_stamp` in place of Numba's stamp (once; importing this module does
    it)."""
    caching._SourceFileBackedLocatorMixin.get_source_stamp = _package_stamp


install()
