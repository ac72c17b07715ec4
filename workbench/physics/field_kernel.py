"""The field's sub-steps as one fused loop over cells, compiled from C on first use.

:func:`integrate` takes the same arguments and computes the same floating-point operations,
in the same order, as the array program :func:`workbench.physics.field_substeps.integrate`
(the C source, ``field_kernel.c``, is built without fused multiply-adds or reordering), so
each field's result is the array program's on that field alone. What differs is the cost:
the array program pays the fixed cost of a numpy call for each of the ~65 operations of each
sub-step, which is nearly all of a single field's time, and streams every intermediate
through memory; the fused loop keeps a loop's cells in registers and cache and does each
field's own count of sub-steps. On x86-64 the loop is compiled for AVX-512, AVX2 and the
baseline, and the loader takes the widest the processor has (the same bits at every width:
element-wise IEEE operations); a toolchain that cannot build the variants gets the
baseline alone (:data:`NO_CLONES_FLAG`).

The library is built with the system C compiler (``$CC``, else ``cc`` or ``gcc``) into a
per-user cache (``$WORKBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/workbench``, else
``~/.cache/workbench``; a directory of the user's own in the temporary directory if that
cannot be written to), named by a hash of the source, the flags and the compiler, and
written atomically, so that concurrent processes share one build. Which integrator the
plant uses is set by ``WORKBENCH_FIELD_KERNEL``: ``auto`` (default: the compiled kernel,
else the array program with a warning), ``c`` (the compiled kernel or an error), ``numpy``
(the array program) or ``torch`` (tensor operations on a torch device, a GPU where there
is one: :mod:`workbench.physics.field_torch`).

Examples
--------
>>> import numpy as np
>>> from workbench.physics.field import NOMINAL_FIELD as p
>>> from workbench.physics import field_substeps
>>> nc, na = p.n_active_cells + p.n_passive_cells, p.n_active_cells
>>> tf, tm = np.full((1, p.n_loops, nc), 200.0), np.full((1, p.n_loops, na), 200.0)
>>> shape = (1, p.n_loops)
>>> args = dict(velocity_m_s=np.full(shape, 1.0), n_sub=np.array([15]), absorbed_w_m=np.full(shape, 900.0),
...             q_ht_m3_s=np.full(shape, 5e-4), t_in_c=np.array([180.0]), t_amb_c=np.array([25.0]), dt_s=15.0)
>>> fused = integrate(p, tf, tm, **args) if available() else field_substeps.integrate(p, tf, tm, **args)
>>> bool(np.array_equal(fused[0], field_substeps.integrate(p, tf, tm, **args)[0]))
True
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from workbench.errors import ConfigError
from workbench.parallel import array_pool, array_threads
from workbench.physics.field import FieldParameters
from workbench.physics.field_substeps import HV_COEFFS, RHO_C_COEFFS, series_decay_limit
from workbench.physics.oil import CORRELATION_RANGE_C

__all__ = ["KERNEL_ENV", "available", "selected", "integrate"]

#: Environment variable choosing the plant's integrator: auto, c, numpy or torch.
KERNEL_ENV = "WORKBENCH_FIELD_KERNEL"

_SOURCE = Path(__file__).with_name("field_kernel.c")
_FLAGS = ("-O3", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
#: Builds the kernel without its AVX-512 and AVX2 variants (where function multiversioning
#: is not supported); the results are the same, bit for bit.
NO_CLONES_FLAG = "-DFIELD_KERNEL_NO_CLONES"
#: Fields per thread below which a batch is not shared among threads (a dispatch costs more).
_FIELDS_PER_THREAD = 8
_C_LONG = np.int64 if ctypes.sizeof(ctypes.c_long) == 8 else np.int32
#: Why the kernel could not be built in this process ("" while it could, or before trying).
_build_failure = ""


class _Constants(ctypes.Structure):
    """``field_constants`` of field_kernel.c."""

    _fields_ = [("n_active", ctypes.c_long), ("n_cells", ctypes.c_long), ("n_loops", ctypes.c_long)] + [
        (name, ctypes.c_double) for name in ("rc0_af", "rc1_af", "rc2_af", "hv0", "hv1", "hv2", "hv3", "hv4",
                                             "metal_capacity", "loss_slope", "aperture_width", "passive_decay_rate",
                                             "t_min", "t_max", "series_decay_limit")]


def _cache_dirs() -> list[Path]:
    """Where the library may be built, in order: the user's cache, else a directory of this
    user's own in the temporary directory (a home that cannot be written to)."""
    if os.environ.get("WORKBENCH_CACHE_DIR"):
        first = Path(os.environ["WORKBENCH_CACHE_DIR"])
    else:
        first = Path(os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")) / "workbench"
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return [first, Path(tempfile.gettempdir()) / f"workbench-cache-{uid}"]


def _writable_dir(candidates: list[Path]) -> Path:
    """The first candidate that exists or can be made, is a directory of this user's and can
    be written to (a library is only ever loaded from such a directory)."""
    for path in candidates:
        try:
            path.mkdir(mode=0o700, parents=True, exist_ok=True)
        except OSError:
            continue
        owned = not hasattr(os, "getuid") or path.stat().st_uid == os.getuid()
        if path.is_dir() and owned and os.access(path, os.W_OK | os.X_OK):
            return path
    raise OSError(f"no writable cache directory among {', '.join(map(str, candidates))}")


def _compiler() -> list[str] | None:
    """The C compiler's command (``$CC`` may hold options too), or None without one."""
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    found = shutil.which("cc") or shutil.which("gcc")
    return [found] if found else None


def _build(extra_flags: tuple[str, ...] = ()) -> Path:
    """The shared library, built into the cache unless a build of the same source, flags and
    compiler is there; raises OSError or CalledProcessError when it cannot be built."""
    cc = _compiler()
    if cc is None:
        raise OSError("no C compiler found ($CC, cc or gcc)")
    version = subprocess.run([*cc, "--version"], capture_output=True, text=True, check=True).stdout
    source = _SOURCE.read_bytes()
    flags = (*_FLAGS, *extra_flags)
    key = hashlib.sha256(b"\0".join([source, " ".join([*cc, *flags]).encode(), version.encode(),
                                     f"{sys.platform} {platform.machine()}".encode()])).hexdigest()[:16]
    cache = _writable_dir(_cache_dirs())
    lib = cache / f"field_kernel-{key}.so"
    if not lib.exists():
        fd, tmp = tempfile.mkstemp(dir=cache, prefix=lib.stem, suffix=".so.tmp")
        os.close(fd)
        try:
            subprocess.run([*cc, *flags, "-o", tmp, str(_SOURCE), "-lm"], capture_output=True, text=True, check=True)
            os.replace(tmp, lib)  # atomic: a concurrent process sees no half-written library
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    return lib


def _load(extra_flags: tuple[str, ...]) -> ctypes.CDLL:
    """The kernel built with ``extra_flags``, loaded, its entry point typed."""
    lib = ctypes.CDLL(str(_build(extra_flags)))
    lib.field_sample.restype = None
    lib.field_sample.argtypes = [ctypes.POINTER(_Constants), ctypes.c_long, ctypes.c_long] + [ctypes.c_void_p] * 11
    return lib


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL | None:
    """The loaded kernel, or None when it cannot be built (the reason in ``_build_failure``)."""
    global _build_failure
    try:
        lib = _load(())
    except (OSError, subprocess.CalledProcessError) as err:
        try:  # a toolchain or loader without function multiversioning: the baseline build alone
            lib = _load((NO_CLONES_FLAG,))
        except (OSError, subprocess.CalledProcessError):
            detail = getattr(err, "stderr", "") or str(err)
            _build_failure = f"the compiled field kernel could not be built: {detail.strip()}"
            return None
    _build_failure = ""
    return lib


def available() -> bool:
    """Whether the compiled kernel is built (or can be) on this machine."""
    return _library() is not None


def selected() -> str:
    """The integrator the plant uses, ``"c"``, ``"numpy"`` or ``"torch"``, by
    ``WORKBENCH_FIELD_KERNEL``.

    Examples
    --------
    >>> selected() in ("c", "numpy", "torch")
    True
    """
    choice = os.environ.get(KERNEL_ENV, "auto").strip().lower()
    if choice not in ("auto", "c", "numpy", "torch"):
        raise ConfigError(f"{KERNEL_ENV} must be auto, c, numpy or torch, got {choice!r}")
    if choice in ("numpy", "torch"):
        return choice
    if available():
        return "c"
    if choice == "c":
        raise ConfigError(f"{KERNEL_ENV}=c: {_build_failure}")
    _warn_fallback(_build_failure)
    return "numpy"


@functools.lru_cache(maxsize=1)
def _warn_fallback(failure: str) -> None:
    warnings.warn(f"{failure}; the plant runs the numpy array program (the same results, slower)",
                  RuntimeWarning, stacklevel=3)


@functools.lru_cache(maxsize=8)
def _constants(p: FieldParameters) -> _Constants:
    af = p.fluid_area_m2
    return _Constants(p.n_active_cells, p.n_active_cells + p.n_passive_cells, p.n_loops,
                      RHO_C_COEFFS[0] * af, RHO_C_COEFFS[1] * af, RHO_C_COEFFS[2] * af, *HV_COEFFS,
                      p.metal_capacity_j_m_k, p.aperture_width_m * 0.00249, p.aperture_width_m,
                      -2.0 * p.passive_loss_w_m_k, *CORRELATION_RANGE_C, series_decay_limit(p))


def integrate(p: FieldParameters, t_fluid_c: np.ndarray, t_metal_c: np.ndarray, velocity_m_s: np.ndarray,
              n_sub: np.ndarray, absorbed_w_m: np.ndarray, q_ht_m3_s: np.ndarray, t_in_c: np.ndarray,
              t_amb_c: np.ndarray, dt_s: float,
              heat_loss_factor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``dt_s`` [s] in ``n_sub`` sub-steps per field, by the compiled kernel; the
    arguments and the result as :func:`workbench.physics.field_substeps.integrate` (the given
    state is not changed)."""
    lib = _library()
    if lib is None:
        raise ConfigError(_build_failure or "the compiled field kernel is not available")
    b, loops = t_fluid_c.shape[:2]
    tf = np.array(t_fluid_c, dtype=float, order="C")  # copies: the caller's state is not changed
    tm = np.array(t_metal_c, dtype=float, order="C")
    per_loop = (b, loops)
    h = np.broadcast_to((dt_s / n_sub.astype(float))[:, None], per_loop)
    arrays = [np.ascontiguousarray(velocity_m_s * h / p.dx_m), np.ascontiguousarray(n_sub, dtype=_C_LONG),
              np.ascontiguousarray(h), p.inner_perimeter_m * np.ascontiguousarray(q_ht_m3_s, dtype=float) ** 0.8,
              np.ascontiguousarray(absorbed_w_m, dtype=float),
              np.ascontiguousarray(np.broadcast_to(t_in_c[:, None], per_loop), dtype=float),
              np.ascontiguousarray(np.broadcast_to(t_amb_c[:, None], per_loop), dtype=float)]
    if heat_loss_factor is not None:
        arrays.append(np.ascontiguousarray(np.broadcast_to(heat_loss_factor, per_loop), dtype=float))
    pointers = [a.ctypes.data for a in arrays] + ([] if heat_loss_factor is not None else [None])
    constants = ctypes.byref(_constants(p))
    n_cells = tf.shape[-1]

    def run(first: int, last: int) -> None:
        work = np.empty(2 * n_cells)
        lib.field_sample(constants, first, last, tf.ctypes.data, tm.ctypes.data, *pointers, work.ctypes.data)

    threads = max(1, min(array_threads(), b // _FIELDS_PER_THREAD))
    if threads > 1:
        bounds = np.linspace(0, b, threads + 1).round().astype(int)
        list(array_pool(threads).map(run, bounds[:-1], bounds[1:]))
    else:
        run(0, b)
    return tf, tm
