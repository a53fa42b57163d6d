"""How one controller's law runs on floats: its Python code, or the compiled step (``law_kernel``).

``Controller(law_kernel=...)`` (and ``DelayCompensator`` through it):

- ``"python"`` (the default): the laws' Python source, the reference, and what the lockstep bags
  and the offline simulator run unless told otherwise;
- ``"compiled"``: ``numba_law_step``, the whole step (steps 1-2, the generated terms, the law's
  algebra, the filter and estimator update) in one numba call, and with ``predictor`` or
  ``profile`` compensation the whole period (prediction and the law's M evaluations) in one
  more. Bit for bit the Python path (tests/suspension_controllers/test_law_kernel.py): the
  generated terms' integer powers go through C pow() as Python's ``**`` does (``libm_pow``).
  ValueError without numba;
- ``"auto"``: compiled where numba is installed, else python.

Only the four model-based laws (``LAW_IDS``) have a compiled step; the others (passive,
zero_force: a few operations) run their Python code whatever the setting. Batches (arrays) are
``Controller.batch_kernel``'s business, not this.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from types import ModuleType
from typing import Protocol

from quarter_car_plant import compiled_integrator

LAW_KERNELS = ("python", "compiled", "auto")
DEFAULT_LAW_KERNEL = "python"
# Controller.name -> numba_law_step's law id
LAW_IDS = {"backstepping": 0, "ii": 1, "adaptive_backstepping": 2, "adaptive_ii": 3}


def check_law_kernel(value: object) -> str:
    if value not in LAW_KERNELS:
        raise ValueError(f"law_kernel must be one of {', '.join(LAW_KERNELS)}, got {value!r}")
    return str(value)


def resolve_law_kernel(value: object) -> str:
    """"python" or "compiled" for a setting (``LAW_KERNELS``); ValueError for "compiled" without numba."""
    kernel = check_law_kernel(value)
    if kernel == "auto":
        return "compiled" if compiled_integrator.available() else "python"
    if kernel == "compiled" and not compiled_integrator.available():
        raise ValueError("law_kernel 'compiled' needs numba (pip install numba); 'python' or 'auto' "
                         "runs without")
    return kernel


class KernelCache(Protocol):
    """numba's on-disk cache of one kernel (``Dispatcher._cache``)."""

    def flush(self) -> None:
        """Drop every entry of the cache."""


class CachedKernel(Protocol):
    """A numba kernel compiled with ``cache=True``."""

    _cache: KernelCache


def _dependency_files() -> list[Path]:
    # the files numba_law_step's kernels run code from (compiled into its cache)
    from suspension_controllers import numba_law_step

    return numba_law_step.source_files()


def dependency_digest() -> str:
    """sha256 of the files ``numba_law_step``'s kernels call into."""
    return hashlib.sha256(b"".join(path.read_bytes() for path in _dependency_files())).hexdigest()


@functools.cache
def compiled_step_module() -> ModuleType:
    """``numba_law_step``, imported; its on-disk cache dropped first if a file it depends on changed.

    numba's cache checks only the timestamp of the file that defines a kernel, so an edit of the
    generated terms or of the plant's RK4 kernel would otherwise leave these kernels running the
    old code from the cache. A digest of those files is kept beside the cache.
    """
    resolve_law_kernel("compiled")  # the clear error without numba
    from suspension_controllers import numba_law_step

    digest = dependency_digest()
    # every cached kernel defined there (what they call is compiled into them, with no cache of its own)
    dispatchers = [value for value in vars(numba_law_step).values()
                   if hasattr(value, "_cache") and hasattr(value, "py_func")
                   and value.py_func.__module__ == numba_law_step.__name__
                   and getattr(value._cache, "cache_path", None)]
    drop_stale_cache(dispatchers, Path(dispatchers[0]._cache.cache_path) / "numba_law_step.dependencies",
                     digest)
    return numba_law_step


def drop_stale_cache(dispatchers: list[CachedKernel], stamp: Path, digest: str) -> bool:
    """Flush the on-disk cache of ``dispatchers`` (numba's ``_cache.flush()``) unless ``stamp`` holds
    ``digest``, then write it there; True if flushed. Two processes may both flush: each then
    recompiles once, which is slow, not wrong."""
    try:
        current = stamp.read_text()
    except OSError:
        current = ""
    if current == digest:
        return False
    for dispatcher in dispatchers:
        dispatcher._cache.flush()
    try:
        stamp.write_text(digest)
    except OSError:  # a read-only cache recompiles in every process, which is still correct
        pass
    return True
