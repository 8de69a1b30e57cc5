"""The results cache: keys, reuse, --fresh, atomic entries."""

from dataclasses import dataclass

import pytest

from comparisons import cache
from comparisons.cache import Cache, code_version, key, memo


@dataclass(frozen=True)
class Params:
    mesh_size: float = 0.1
    relaxation_time: float = float("inf")


def test_key_depends_on_name_arguments_and_code_version():
    base = key("run", Params())
    assert key("run", Params()) == base
    assert key("other", Params()) != base
    assert key("run", Params(mesh_size=0.05)) != base
    assert key("run", Params(), version="0" * 16) != base
    # repr of floats: 0.1 and 0.1000000000000001 are different runs.
    assert key("run", Params(mesh_size=0.1000000000000001)) != base


def test_code_version_is_a_hash_of_the_source():
    assert len(code_version()) == 16 and int(code_version(), 16) >= 0


def test_code_version_changes_when_a_source_file_is_edited(tmp_path, monkeypatch):
    """The property the cache relies on: any edit to the packages' source gives a new version."""
    import shutil

    for package in cache._PACKAGES:
        shutil.copytree(cache._ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(cache, "_ROOT", tmp_path)
    code_version.cache_clear()
    try:
        before = code_version()
        code_version.cache_clear()
        assert code_version() == before  # the same source hashes the same
        for package in cache._PACKAGES:  # an edit (one byte) in any of the three packages counts
            source = sorted((tmp_path / package).rglob("*.py"))[-1]
            original = source.read_bytes()
            source.write_bytes(original + b"#")
            code_version.cache_clear()
            assert code_version() != before, package
            source.write_bytes(original)
        code_version.cache_clear()
        assert code_version() == before
        (tmp_path / "lagrangian" / "new_module.py").write_text("")  # a new file counts too
        code_version.cache_clear()
        assert code_version() != before
    finally:
        code_version.cache_clear()  # the next caller hashes the real tree again


def _counting():
    calls = []

    @memo
    def square(p: Params, power: int = 2) -> float:
        calls.append(p)
        return p.mesh_size**power

    return square, calls


def test_memo_reuses_a_stored_result_and_recomputes_with_fresh(tmp_path):
    square, calls = _counting()
    previous = cache.use(Cache(tmp_path))
    try:
        assert square(Params()) == square(Params()) and len(calls) == 1
        assert square(Params(), power=3) != square(Params()) and len(calls) == 2
        cache.use(Cache(tmp_path))  # a new process: the entry is on disk
        square(Params())
        assert len(calls) == 2 and cache.ACTIVE.hits == 1
        cache.use(Cache(tmp_path, fresh=True))
        square(Params())
        assert len(calls) == 3 and cache.ACTIVE.hits == 0
    finally:
        cache.use(previous)


def test_disabled_cache_always_computes(tmp_path, monkeypatch):
    square, calls = _counting()
    # A disabled cache writes nowhere: not even in the working folder (a folder of None read as
    # "." or "" would put its entries here).
    monkeypatch.chdir(tmp_path)
    previous = cache.use(Cache(None))
    try:
        square(Params())
        square(Params())
        assert len(calls) == 2 and not list(tmp_path.iterdir())
    finally:
        cache.use(previous)


def test_an_unreadable_entry_is_recomputed(tmp_path):
    square, calls = _counting()
    previous = cache.use(Cache(tmp_path))
    try:
        square(Params())
        (entry,) = tmp_path.glob("*.pickle")
        entry.write_bytes(b"not a pickle")
        assert square(Params()) == 0.1**2 and len(calls) == 2
        assert not list(tmp_path.glob("*.partial"))  # every write was whole
    finally:
        cache.use(previous)


def _rehash() -> None:
    """Forget the environment read so far (it is read once per process)."""
    cache.environment.cache_clear()
    cache.environment_version.cache_clear()


@pytest.fixture
def environment_rehashed():
    """The real environment again after the test, whatever it patched."""
    _rehash()
    yield
    _rehash()


def _installed_but(name: str, version: str | None):
    """``importlib.metadata.version`` as if ``name`` were at ``version`` (``None``: not installed)."""
    from importlib import metadata

    real = metadata.version

    def version_of(distribution: str) -> str:
        if distribution != name:
            return real(distribution)
        if version is None:
            raise metadata.PackageNotFoundError(distribution)
        return version

    return version_of


@pytest.mark.parametrize("dependency", cache.NUMERICAL_DEPENDENCIES)
def test_upgrading_a_numerical_dependency_changes_the_cache_key(dependency, monkeypatch, environment_rehashed):
    before = key("run", Params())
    monkeypatch.setattr(cache.metadata, "version", _installed_but(dependency, "9999.0"))
    _rehash()
    assert cache.environment()[dependency] == "9999.0"
    assert key("run", Params()) != before


def test_a_missing_dependency_is_a_marker_in_the_key_not_an_error(monkeypatch, environment_rehashed):
    before = key("run", Params())
    monkeypatch.setattr(cache.metadata, "version", _installed_but("gmsh", None))
    _rehash()
    assert cache.environment()["gmsh"] == cache.NOT_INSTALLED
    assert key("run", Params()) != before


@pytest.mark.parametrize("attribute", ["machine", "system", "python_version"])
def test_another_platform_or_python_changes_the_cache_key(attribute, monkeypatch, environment_rehashed):
    import platform

    before = key("run", Params())
    monkeypatch.setattr(platform, attribute, lambda: "elsewhere")
    _rehash()
    assert key("run", Params()) != before


def test_after_an_upgrade_a_warm_cache_computes_again(tmp_path, monkeypatch, environment_rehashed):
    """The report's view of the key: the same entry, looked up after ``pip install -U numpy``."""
    square, calls = _counting()
    previous = cache.use(Cache(tmp_path))
    try:
        square(Params())
        cache.use(Cache(tmp_path))
        square(Params())
        assert len(calls) == 1  # warm
        monkeypatch.setattr(cache.metadata, "version", _installed_but("numpy", "9999.0"))
        _rehash()
        cache.use(Cache(tmp_path))
        square(Params())
        assert len(calls) == 2 and cache.ACTIVE.hits == 0  # cold
    finally:
        cache.use(previous)


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_cache_entries_get_the_permissions_of_the_umask(umask, mode, tmp_path):
    import os
    import stat

    previous = os.umask(umask)
    try:
        assert cache.current_umask() == umask
        Cache(tmp_path).store("run", (Params(),), 1.0)
    finally:
        os.umask(previous)
    (entry,) = tmp_path.glob("*.pickle")
    assert stat.S_IMODE(entry.stat().st_mode) == mode
