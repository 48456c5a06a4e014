"""``python -m app.prebuild`` (the image's build step): what it waits for, when it refuses."""

from __future__ import annotations

import pytest
from filelock import FileLock

from app import prebuild
from solver.api import jit_available


def test_pending_and_built_libraries_are_told_apart(tmp_path):
    """A library is pending while its build lock is held; a lock file left by a finished
    build (the file stays, the kernel lock went with its holder) is not pending."""
    names = ("a-1.so", "a-1.so.lock", "b-2.so", "c-3.so.part-99", "jit-4.o", "jit-5.part")
    for name in (*names, "notes.txt"):
        (tmp_path / name).write_text("")
    held = FileLock(str(tmp_path / "b-2.so.lock"))
    held.acquire()
    try:
        assert prebuild.libraries(str(tmp_path)) == ["a-1.so", "b-2.so", "jit-4.o"]
        assert [p.rsplit("/", 1)[1] for p in prebuild.pending(str(tmp_path))] == ["b-2.so.lock"]
    finally:
        held.release()
    assert prebuild.pending(str(tmp_path)) == []


def test_without_a_compiler_it_fails_before_any_warm_up(monkeypatch, capsys):
    monkeypatch.setenv("LOOPBEND_JIT", "0")
    assert prebuild.main([]) == 1
    assert "no C compiler" in capsys.readouterr().err


@pytest.mark.skipif(not jit_available(), reason="no C compiler: the first check answers")
def test_without_a_writable_cache_it_fails(monkeypatch, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(blocker / "cache"))  # under a file
    assert prebuild.main([]) == 1
    assert "not writable" in capsys.readouterr().err
