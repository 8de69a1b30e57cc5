"""Reusing results already computed: a content-keyed cache on disk.

A result is stored under a key built from everything that decides it: a
name for the computation (``"channel/lagrangian"``, say), its arguments (a
scene's resolved parameters, as plain data), the **code version**, a hash
of every source file of the three packages, and the **environment**: the
installed versions of the numerical dependencies
(:data:`NUMERICAL_DEPENDENCIES`), Python's and the platform's
(:func:`environment`).  A re-run of the report (or of a sweep) therefore
reuses a result exactly when nothing that could change it has changed; an
edit to any module, committed or not, or an upgrade of numpy, scipy, numba,
gmsh or scikit-fem invalidates them all.  That is deliberately coarse: the
cache cannot tell which module a result depends on, and a stale result in a
verification report is worse than a slow report.

Entries are pickles written atomically (temporary file, then rename), so an
interrupted run never leaves a half-written entry, and two processes that
compute the same entry at once both write a whole one.  They get the
permissions of any file the user writes (:func:`current_umask`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import platform
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, TypeVar

_ROOT = Path(__file__).resolve().parent.parent
_PACKAGES = ("comparisons", "lagrangian", "pvfem")

#: The installed distributions whose version can change a cached result: the array and
#: linear-algebra libraries (numpy brings its BLAS), the compiled kernels (numba and its
#: code generator llvmlite), the mesher and the FEM.  VTK only writes the frames' files and
#: matplotlib and pyvista only draw, all from results at every report (the cache holds
#: arrays, no pictures), so their versions do not change an entry.
NUMERICAL_DEPENDENCIES = ("numpy", "scipy", "numba", "llvmlite", "gmsh", "scikit-fem")
#: The version :func:`environment` gives a dependency that is not installed.
NOT_INSTALLED = "not installed"

T = TypeVar("T")


@functools.cache
def code_version() -> str:
    """A 16-hex-digit hash of the source of ``comparisons``, ``lagrangian`` and ``pvfem``.

    Unlike :func:`comparisons.output.version` (the git description), it
    tells apart two uncommitted states of the tree, and is the same for the
    same source in any clone.
    """
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            digest.update(str(path.relative_to(_ROOT)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def environment() -> dict[str, str]:
    """The installed versions of :data:`NUMERICAL_DEPENDENCIES`, Python's and the platform's.

    Returns
    -------
    dict of str to str
        ``python`` (implementation and version), ``system`` and ``machine``
        (:func:`platform.system`, :func:`platform.machine`), then one entry
        per dependency: its version from :func:`importlib.metadata.version`,
        or :data:`NOT_INSTALLED`.
    """
    versions = {
        "python": f"{sys.implementation.name} {platform.python_version()}",
        "system": platform.system(),
        "machine": platform.machine(),
    }
    for name in NUMERICAL_DEPENDENCIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = NOT_INSTALLED  # a key still, and a new one once it is installed
    return versions


@functools.cache
def environment_version() -> str:
    """A 16-hex-digit hash of :func:`environment`: the same installation gives the same one."""
    text = json.dumps(environment(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _plain(value: Any) -> Any:
    """A JSON-encodable, order-stable form of ``value`` (dataclasses by their fields)."""
    from dataclasses import asdict, is_dataclass

    if is_dataclass(value) and not isinstance(value, type):
        return {"__class__": type(value).__qualname__, **_plain(asdict(value))}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float):
        return repr(value)  # exact, and inf/nan survive
    return value


def key(name: str, *args: Any, version: str | None = None) -> str:
    """The cache key of computation ``name`` on ``args`` under the current (or given) code version
    and the installed dependencies (:func:`environment_version`)."""
    text = json.dumps([name, _plain(args), version or code_version(), environment_version()],
                      sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def current_umask() -> int:
    """The process's umask, read without changing it.

    ``os.umask`` can only be read by setting it, and for that moment every
    file another thread creates gets the temporary mask (the report's pools
    and callbacks run in threads).  Linux states it in ``/proc/self/status``
    (since 4.7); elsewhere the set-and-restore is the only way.
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o077)  # a private mask for the moment it is in force
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all, with the permissions of the user's umask."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.chmod(temporary, 0o666 & ~current_umask())  # mkstemp makes files private (0600)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@dataclass
class Cache:
    """Results on disk under ``folder``; ``fresh`` recomputes (and overwrites) every entry.

    ``hits`` and ``misses`` count lookups, for the report's front page.
    ``folder=None`` disables the cache (every lookup computes).  ``observer``
    (optional) is told of every ``"hit"``, ``"miss"`` and ``"store"`` (with the
    value): the report's progress bars (:mod:`comparisons.progress`).
    """

    folder: Path | None
    fresh: bool = False
    hits: int = 0
    misses: int = 0
    observer: Callable[..., None] | None = None
    # The counts and the observer's bars are shared by the threads of a report that runs several
    # bisections at once (comparisons.studies.blocking.ladders).
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)
    #: ``(name, args) -> Future or None``: a call of ``(name, args)`` another process has started (a full
    #: report's pool, :meth:`comparisons.studies.channel.TransitPool.claim`), whose result :meth:`get`
    #: waits for instead of computing it again.
    pending: Callable[[str, tuple], Any] | None = field(default=None, repr=False, compare=False)

    def _path(self, name: str, args: tuple) -> Path:
        return Path(self.folder) / f"{key(name, *args)}.pickle"

    def lookup(self, name: str, args: tuple) -> tuple[bool, Any]:
        """``(True, value)`` if ``(name, args)`` is stored (and not ``fresh``), else ``(False, None)``."""
        if self.folder is not None and not self.fresh:
            path = self._path(name, args)
            if path.exists():
                try:
                    value = pickle.loads(path.read_bytes())
                except (pickle.UnpicklingError, EOFError, AttributeError, ImportError):
                    pass  # an entry from an incompatible state: recompute it
                else:
                    self._count("hit")
                    return True, value
        self._count("miss")
        return False, None

    def _count(self, event: str, value: Any = None) -> None:
        with self._lock:
            if event == "hit":
                self.hits += 1
            elif event == "miss":
                self.misses += 1
            if self.observer is not None:
                self.observer(event, value)

    def holds(self, name: str, args: tuple) -> bool:
        """Whether a lookup of ``(name, args)`` would find a stored value (not counted as a lookup)."""
        return self.folder is not None and not self.fresh and self._path(name, args).exists()

    def store(self, name: str, args: tuple, value: Any) -> None:
        """Keep ``value`` as the result of ``(name, args)`` (nothing when the cache is disabled)."""
        if self.folder is not None:
            atomic_write_bytes(self._path(name, args), pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        self._count("store", value)

    def get(self, name: str, args: tuple, compute: Callable[[], T]) -> T:
        """``compute()``, or its stored value for ``(name, args)`` under the current code, or the
        result of the same call already started elsewhere (:attr:`pending`)."""
        found, value = self.lookup(name, args)
        if not found:
            started = self.pending(name, args) if self.pending is not None else None
            value = started.result() if started is not None else compute()
            self.store(name, args, value)
        return value


#: The cache the report's studies use; :func:`comparisons.report.write_report` sets it.
ACTIVE = Cache(folder=None)


def cached(name: str, args: tuple, compute: Callable[[], T]) -> T:
    """Look ``(name, args)`` up in the :data:`ACTIVE` cache."""
    return ACTIVE.get(name, args, compute)


def use(cache: Cache) -> Cache:
    """Make ``cache`` the :data:`ACTIVE` one; return the previous one."""
    global ACTIVE
    previous, ACTIVE = ACTIVE, cache
    return previous


def memo(function: Callable[..., T]) -> Callable[..., T]:
    """Decorate a study's computation so that its calls go through the :data:`ACTIVE` cache.

    The key is the function's qualified name and its arguments, which must be
    plain data or dataclasses (a scene's parameters).  Outside a report (the
    tests, a spawned worker) the active cache is disabled and the function is
    simply called.
    """
    name = f"{function.__module__}.{function.__qualname__}"

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> T:
        return ACTIVE.get(name, (args, kwargs), lambda: function(*args, **kwargs))

    wrapper.uncached = function  # type: ignore[attr-defined]
    wrapper.cache_name = name  # type: ignore[attr-defined]
    return wrapper
