"""The compiled cache's writes: two processes saving entries of one function at once (parallel tests, a sweep's
workers) must not interleave numba's read-index / write-index / write-data sequence."""

import fcntl
import threading

from numba.core import caching

import flexbase._jit  # noqa: F401 (installs the locked save)


def test_a_cache_save_waits_while_another_process_saves_into_the_same_index(tmp_path):
    cache = caching.IndexDataCacheFile(str(tmp_path), "fn", ("stamp", 1))
    with open(cache._index_path + ".lock", "a") as held:  # what another process's save holds
        fcntl.flock(held, fcntl.LOCK_EX)
        saver = threading.Thread(target=cache.save, args=(("sig", "cpu"), {"code": 1}))
        saver.start()
        saver.join(0.5)
        assert saver.is_alive(), "the save went ahead while the index was locked"
        assert cache.load(("sig", "cpu")) is None
    saver.join(10.0)
    assert not saver.is_alive()
    assert cache.load(("sig", "cpu")) == {"code": 1}
