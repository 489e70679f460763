"""xatlas runs in a child process (radiosity_core.atlas_process) because xatlas 0.0.11 can crash
or hang by itself; a lost child is replaced and the same answer comes back.

xatlas also loses a child by itself, about once in 5000 atlases (a segmentation fault): so these
tests look only at the children they kill or stop, by pid in atlas_process.lost, and ignore any
other loss (a plain count once read 2 for 1 in CI)."""
import os
import signal

import numpy as np
import pytest

from radiosity_core import atlas_process, scenes
from radiosity_core.unwrap import regions, unwrap

pytestmark = pytest.mark.skipif(os.name != "posix", reason="uses POSIX signals on the child")


@pytest.fixture
def block():
    s, faces = scenes.cornell_box()
    m = next(m for m in s.meshes if m.first_face == faces["tall_block"][0])
    return lambda: unwrap(m.vertices, m.polygons, regions(m.polygons, m.material), texel_density=40, padding=3)


def ours(before, child):
    """The losses since index `before` of atlas_process.lost that are `child`'s."""
    return [entry for entry in atlas_process.lost[before:] if entry[0] == child.pid]


@pytest.mark.parametrize("replacement_crashes", [False, True], ids=["alone", "replacement-crashes-too"])
def test_a_killed_child_is_replaced_and_gives_the_same_uvs(block, monkeypatch, replacement_crashes):
    first = block()
    child = atlas_process._process
    assert child is not None and child.poll() is None, "the atlas is made in a live child process"
    assert child.pid != os.getpid()
    if replacement_crashes:                 # a spontaneous loss on top of ours: must not fail the test
        start, crashed = atlas_process._start, []

        def start_and_crash():
            p = start()
            if not crashed:
                os.kill(p.pid, signal.SIGSEGV)
                p.wait()
                crashed.append(p)
            return p
        monkeypatch.setattr(atlas_process, "_start", start_and_crash)
    before = len(atlas_process.lost)
    os.kill(child.pid, signal.SIGKILL)      # what a segmentation fault in xatlas looks like
    child.wait()
    again = block()
    assert ours(before, child) == [(child.pid, -signal.SIGKILL)], "the killed child is counted once"
    if replacement_crashes:
        # the replacement we crashed is counted once too (counted by pid: a loss of xatlas' own
        # during the test is none of ours)
        assert len(crashed) == 1 and ours(before, crashed[0]) == [(crashed[0].pid, -signal.SIGSEGV)]
    assert atlas_process._process.pid != child.pid
    assert np.array_equal(first.uv, again.uv) and first.size == again.size


def test_a_hung_child_is_killed_after_the_timeout(block, monkeypatch):
    first = block()
    child = atlas_process._process
    monkeypatch.setattr(atlas_process, "TIMEOUT_BASE", 1.0)
    before = len(atlas_process.lost)
    os.kill(child.pid, signal.SIGSTOP)      # what xatlas' lost-wakeup deadlock looks like
    again = block()
    assert child.poll() is not None, "the hung child was killed"
    assert ours(before, child) == [(child.pid, -signal.SIGKILL)], "the hung child is counted once"
    assert atlas_process._process.pid != child.pid
    assert np.array_equal(first.uv, again.uv)


def test_the_child_leaves_after_its_quota_and_the_next_one_answers(block, monkeypatch):
    first = block()
    atlas_process._stop()
    monkeypatch.setenv("RADIOSITY_XATLAS_KEEP", "1")    # every answer is its child's last
    start, started = atlas_process._start, []
    monkeypatch.setattr(atlas_process, "_start", lambda: started.append(start()) or started[-1])
    before = len(atlas_process.lost)
    for _ in range(3):
        assert np.array_equal(block().uv, first.uv)
        assert atlas_process._process is None, "the child left after its quota"
    left = {p.pid for p in started if p.returncode == 0}
    assert len(left) == 3, "one child per answer, each leaving by itself"
    assert not [entry for entry in atlas_process.lost[before:] if entry[0] in left], \
        "a child that leaves after its quota is not a crash"
