"""The plants' Numba kernels loaded without Numba's search for a BLAS.

The first kernel a process loads (from the cache or compiled) sets Numba's CPU target up, and
that imports ``scipy.linalg`` to look for a BLAS (``numba/np/linalg.py: ensure_blas``) when SciPy
is installed, as the ``plot`` extra and rotorpy install it: 0.2-0.3 s of the bridge's 1 s start-up
(``scripts/plant_startup.py``), for kernels that call no BLAS (no ``np.dot``, ``@`` or ``np.linalg``
in ``paper_plant.py`` or ``f450_plant.py``). ``without_blas_search`` makes that search find nothing,
and ``scipy.linalg`` importable again afterwards, for whoever else needs it. (Numba imports ``scipy``
itself to check its version: 0.02 s.)
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

LINALG = "scipy.linalg"


@contextmanager
def without_blas_search() -> Iterator[None]:
    """Inside: ``import scipy.linalg`` fails, so Numba sets its target up with no BLAS. A kernel that
    needed one would fail to compile with Numba's "scipy 0.16+ is required" error, not run wrong."""
    if LINALG in sys.modules:  # imported already: nothing left to save
        yield
        return
    sys.modules[LINALG] = None  # type: ignore[assignment]  # the import system's "not importable"
    try:
        yield
    finally:
        if sys.modules.get(LINALG, 0) is None:
            del sys.modules[LINALG]
