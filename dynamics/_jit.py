"""The one njit decorator of the kernels: cached, GIL-free, fastmath off (IEEE NaN checks must work).

numba's on-disk cache is keyed on each function's own source file, not on the modules it reads
constants from (``dynamics.layout``). So the whole cache of this package is dropped whenever any
source file of the package changes: a stamp of their hash sits beside the cache files.
"""

import hashlib
from pathlib import Path

from numba import njit

_PKG = Path(__file__).resolve().parent


def _sources_hash():
    h = hashlib.sha256()
    for f in sorted(_PKG.rglob("*.py")):
        h.update(f.relative_to(_PKG).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _invalidate_stale_cache():
    stamp = _PKG / "__pycache__" / "kernels.stamp"
    digest = _sources_hash()
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for f in list(_PKG.rglob("*.nbi")) + list(_PKG.rglob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install: numba falls back to compiling in memory
        pass


_invalidate_stale_cache()

kernel = njit(cache=True, nogil=True, error_model="numpy")

# inlined into the caller by numba (its IR), for the hot helpers whose tuples of intermediates would
# otherwise be passed through memory between two calls
kernel_inline = njit(cache=True, nogil=True, error_model="numpy", inline="always")
