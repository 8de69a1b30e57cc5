"""Reusing results already computed: a content-keyed cache on disk.

A result is stored under a key built from everything that decides it: a
name for the computation (``"channel/lagrangian"``, say), its arguments (a
scene's resolved parameters, as plain data) and the **code version**, a hash
of every source file of the three packages.  A re-run of the report (or of a
sweep) therefore reuses a result exactly when nothing that could change it
has changed; an edit to any module, committed or not, invalidates them all.
That is deliberately coarse: the cache cannot tell which module a result
depends on, and a stale result in a verification report is worse than a
slow report.

Entries are pickles written atomically (temporary file, then rename), so an
interrupted run never leaves a half-written entry, and two processes that
compute the same entry at once both write a whole one.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, TypeVar

_ROOT = Path(__file__).resolve().parent.parent
_PACKAGES = ("comparisons", "lagrangian", "pvfem")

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
    """The cache key of computation ``name`` on ``args`` under the current (or given) code version."""
    text = json.dumps([name, _plain(args), version or code_version()], sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.chmod(temporary, 0o644)  # mkstemp makes files private; results are for sharing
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
                    self.hits += 1
                    if self.observer is not None:
                        self.observer("hit")
                    return True, value
        self.misses += 1
        if self.observer is not None:
            self.observer("miss")
        return False, None

    def holds(self, name: str, args: tuple) -> bool:
        """Whether a lookup of ``(name, args)`` would find a stored value (not counted as a lookup)."""
        return self.folder is not None and not self.fresh and self._path(name, args).exists()

    def store(self, name: str, args: tuple, value: Any) -> None:
        """Keep ``value`` as the result of ``(name, args)`` (nothing when the cache is disabled)."""
        if self.folder is not None:
            atomic_write_bytes(self._path(name, args), pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        if self.observer is not None:
            self.observer("store", value)

    def get(self, name: str, args: tuple, compute: Callable[[], T]) -> T:
        """``compute()``, or its stored value for ``(name, args)`` under the current code."""
        found, value = self.lookup(name, args)
        if not found:
            value = compute()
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
    return wrapper
