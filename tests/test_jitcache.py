"""The package's compiled kernels are cached under a stamp of every kernel module
(tensegrity_mj.jitcache): an edit of one module can never leave another module's cached kernel
with the old copy of the code it calls."""

from numba import njit
from numba.core import caching

from tensegrity_mj import jitcache, trajectory


def test_the_package_stamp_is_numbas_own_and_the_digest_of_every_kernel_module(tmp_path):
    assert caching._SourceFileBackedLocatorMixin.get_source_stamp is jitcache._package_stamp
    # a cached kernel of the package: its index's stamp carries the digest of all kernel modules
    dispatcher = trajectory._dense_kernel
    locator = dispatcher._cache._impl.locator
    own, digest = locator.get_source_stamp()
    assert own == jitcache._NUMBA_STAMP(locator)
    assert digest == jitcache.kernel_sources_digest() and len(digest) == 32
    # the digest reads every module that defines compiled code, and only those
    modules = [
        p.relative_to(jitcache.PACKAGE_DIR).as_posix()
        for p in sorted(jitcache.PACKAGE_DIR.rglob("*.py"))
        if b"njit" in p.read_bytes() or b"@intrinsic" in p.read_bytes()
    ]
    assert {"forces.py", "stress.py", "trajectory.py", "analytic/kernels.py"} <= set(modules)
    assert "spec.py" not in modules
    # a function outside the package keeps Numba's key
    src = tmp_path / "outside.py"
    src.write_text("def f(x):\n    return x + 1\n")
    outside = caching.InTreeCacheLocator.from_function(njit(lambda x: x).py_func, str(src))
    assert outside.get_source_stamp() == jitcache._NUMBA_STAMP(outside)


def test_a_change_in_one_kernel_module_changes_every_kernels_stamp(monkeypatch, tmp_path):
    """The digest follows the text of each kernel module: a copy of the package with one module
    edited gets another digest (so every cached kernel's index no longer matches)."""
    import shutil

    copy = tmp_path / "pkg"
    shutil.copytree(jitcache.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(jitcache, "PACKAGE_DIR", copy)
    jitcache.kernel_sources_digest.cache_clear()
    try:
        before = jitcache.kernel_sources_digest()
        jitcache.kernel_sources_digest.cache_clear()
        assert jitcache.kernel_sources_digest() == before  # the same text, the same digest
        path = copy / "trajectory.py"
        path.write_text(path.read_text() + "\n# an edit\n")
        jitcache.kernel_sources_digest.cache_clear()
        assert jitcache.kernel_sources_digest() != before
        path = copy / "spec.py"  # no compiled code: not in the digest
        jitcache.kernel_sources_digest.cache_clear()
        edited = jitcache.kernel_sources_digest()
        path.write_text(path.read_text() + "\n# an edit\n")
        jitcache.kernel_sources_digest.cache_clear()
        assert jitcache.kernel_sources_digest() == edited
    finally:
        monkeypatch.undo()
        jitcache.kernel_sources_digest.cache_clear()
    assert len(jitcache.kernel_sources_digest()) == 32  # the real package again
