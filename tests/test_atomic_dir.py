"""avc.io.atomic_dir: a folder of outputs is swapped in whole, also with concurrent writers."""
import multiprocessing as mp
import os
import time

import pytest

import avc.io

from avc.io import atomic_dir

N_FILES = 12


def _writer(out, tag, barrier):
    barrier.wait()
    for _ in range(3):
        with atomic_dir(out) as d:
            for i in range(N_FILES):
                (d / f"f{i:02d}.txt").write_text(f"{tag}\n")
                time.sleep(0.0005)


def _sets(out):
    names = sorted(os.listdir(out))
    return names, {(out / n).read_text() for n in names}


@pytest.mark.parametrize("exchange", ["renameat2", "rename-aside"])
def test_two_concurrent_writers_leave_one_complete_set(tmp_path, monkeypatch, exchange):
    """20 trials of two processes writing distinct contents to the same folder: every trial ends with
    no error, no leftover temporary folder, and exactly one writer's complete set (with the atomic
    exchange of Linux, and with the fallback that renames the old folder aside)."""
    if exchange == "rename-aside":
        monkeypatch.setattr(avc.io, "_exchange", lambda a, b: False)
    ctx = mp.get_context("fork")
    for trial in range(20):
        out = tmp_path / f"t{trial}" / "out"
        if trial % 2:                              # half the trials start from an existing set
            with atomic_dir(out) as d:
                (d / "f00.txt").write_text("old\n")
        barrier = ctx.Barrier(2)
        ps = [ctx.Process(target=_writer, args=(out, tag, barrier)) for tag in ("A", "B")]
        for p in ps:
            p.start()
        for p in ps:
            p.join(60)
        assert [p.exitcode for p in ps] == [0, 0], f"trial {trial}: a writer failed"
        names, contents = _sets(out)
        assert names == [f"f{i:02d}.txt" for i in range(N_FILES)], f"trial {trial}: {names}"
        assert contents in ({"A\n"}, {"B\n"}), f"trial {trial}: mixed set {contents}"
        assert os.listdir(out.parent) == ["out"], f"trial {trial}: leftovers {os.listdir(out.parent)}"


def test_a_fault_midway_leaves_the_old_set(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        for i in range(3):
            (d / f"f{i}.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "f0.txt").write_text("new")
            raise RuntimeError("fault after one file")
    assert {p.name: p.read_text() for p in out.iterdir()} == {f"f{i}.txt": "old" for i in range(3)}
    assert os.listdir(tmp_path) == ["out"]


def test_an_existing_file_is_refused_and_kept(tmp_path):
    out = tmp_path / "out"
    out.write_text("not a folder")
    with pytest.raises(NotADirectoryError):
        with atomic_dir(out) as d:
            (d / "a.txt").write_text("x")
    assert out.read_text() == "not a folder" and os.listdir(tmp_path) == ["out"]


def test_a_user_folder_with_subfolders_or_the_cwd_is_updated_in_place(tmp_path, monkeypatch):
    """Not swapped (its inode stays, its subfolder and files stay): each file replaced whole."""
    out = tmp_path / "home"
    (out / "projects").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    ino = out.stat().st_ino
    with atomic_dir(out) as d:
        (d / "a.txt").write_text("new")
    assert out.stat().st_ino == ino and (out / "a.txt").read_text() == "new"
    assert sorted(os.listdir(out)) == ["a.txt", "notes.txt", "projects"]
    flat = tmp_path / "flat"
    flat.mkdir()
    monkeypatch.chdir(flat)
    with atomic_dir(".") as d:
        (d / "a.txt").write_text("here")
    assert flat.stat().st_ino == os.stat(".").st_ino and (flat / "a.txt").read_text() == "here"
    assert sorted(os.listdir(tmp_path)) == ["flat", "home"]
