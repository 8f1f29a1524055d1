"""Compiled kernels: the one module that imports numba.

Where a stage's cost is the per-call overhead of many small numpy operations (a press on a
few dozen faces, a Newton step on 6 x 6 systems), its inner loop is written as a plain
Python function over arrays and compiled by `kernel`. Kernels are compiled on first call
and cached on disk (numba's cache: beside the module, or the user's cache folder when the
package folder is read-only), so a process pays the compilation once per machine.

Kernels keep IEEE semantics (no ``fastmath``): they give the numpy code's results up to
the order of summation.
"""

from __future__ import annotations

import numba

__all__ = ["kernel"]


def kernel(fn):
    """Compile ``fn`` in nopython mode, cached, releasing the GIL."""
    return numba.njit(cache=True, nogil=True)(fn)
