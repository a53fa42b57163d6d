"""rig_runtime.shm_cleanup on a fake /dev/shm and a fake /proc: only unlocked, unmapped port pairs go."""

from __future__ import annotations

import mmap
from pathlib import Path

import pytest

from rig_runtime.shm_cleanup import mapped_paths, remove_orphan_ports, unshared

ORPHAN = ("fastrtps_port54163", "sem.fastrtps_port54163_mutex")  # the pair a SIGKILL left here


def _shm(tmp_path: Path, *names: str) -> Path:
    shm = tmp_path / "shm"
    shm.mkdir()
    for name in names:
        (shm / name).write_bytes(b"x")
    return shm


def _remaining(shm: Path) -> set[str]:
    return {p.name for p in shm.iterdir()}


def _maps_line(path: Path) -> str:
    return f"7f3c2a000000-7f3c2a00d000 rw-s 00000000 00:1a 1234                       {path}\n"


def test_an_unlocked_unmapped_pair_is_removed_and_nothing_else(tmp_path: Path) -> None:
    others = {
        "fastrtps_port7004_el",                  # a lock file: the tool's business
        "fastrtps_84ff529789b3e1fb",             # a segment ...
        "fastrtps_84ff529789b3e1fb_el",          # ... with its lock
        "fastrtps_port10161",                    # a port file without its mutex
        "sem.fastrtps_port10163_mutex",          # a mutex without its port file
        "fastrtps_port12345x", "sem.fastrtps_port12345x_mutex",  # not a port name
        "lttng-ust-wait-6",                      # another program's file
    }
    shm = _shm(tmp_path, *ORPHAN, *others)
    assert remove_orphan_ports(shm, mapped=lambda: (set(), True)) == list(ORPHAN)
    assert _remaining(shm) == others


@pytest.mark.parametrize("lock", ["_el", "_sl"])
def test_a_port_with_its_lock_file_is_kept(tmp_path: Path, lock: str) -> None:
    shm = _shm(tmp_path, *ORPHAN, ORPHAN[0] + lock)
    assert remove_orphan_ports(shm, mapped=lambda: (set(), True)) == []
    assert _remaining(shm) == {*ORPHAN, ORPHAN[0] + lock}


@pytest.mark.parametrize("mapped_file", ORPHAN)
def test_a_mapped_pair_is_kept(tmp_path: Path, mapped_file: str) -> None:
    shm = _shm(tmp_path, *ORPHAN, "fastrtps_port54161", "sem.fastrtps_port54161_mutex")
    proc = tmp_path / "proc"
    (proc / "4242").mkdir(parents=True)
    python = "00400000-00452000 r-xp 00000000 08:02 1 /usr/bin/python3\n"
    (proc / "4242" / "maps").write_text(_maps_line(shm / mapped_file) + python)
    removed = remove_orphan_ports(shm, mapped=lambda: mapped_paths(proc))
    assert removed == ["fastrtps_port54161", "sem.fastrtps_port54161_mutex"]
    assert _remaining(shm) == set(ORPHAN)


def test_a_process_whose_maps_cannot_be_read_is_covered_by_the_lease(tmp_path: Path) -> None:
    shm = _shm(tmp_path, *ORPHAN, "fastrtps_port54161", "sem.fastrtps_port54161_mutex")
    proc = tmp_path / "proc"
    (proc / "17" / "maps").mkdir(parents=True)  # reading it fails, as a non-dumpable process's would
    assert mapped_paths(proc) == (set(), False)
    with open(shm / "fastrtps_port54161", "r+b") as held, mmap.mmap(held.fileno(), 0):
        assert unshared(shm / "fastrtps_port54161") is False  # this process maps it
        assert unshared(shm / ORPHAN[0]) is True
        assert remove_orphan_ports(shm, mapped=lambda: mapped_paths(proc)) == list(ORPHAN)
    assert _remaining(shm) == {"fastrtps_port54161", "sem.fastrtps_port54161_mutex"}


def test_without_leases_an_incomplete_scan_removes_nothing(tmp_path: Path) -> None:
    shm = _shm(tmp_path, *ORPHAN)
    assert remove_orphan_ports(shm, mapped=lambda: (set(), False), probe=lambda _p: None) == []
    assert remove_orphan_ports(shm, mapped=lambda: (set(), True), probe=lambda _p: None) == list(ORPHAN)


def test_processes_that_vanish_while_read_are_skipped(tmp_path: Path) -> None:
    proc = tmp_path / "proc"
    (proc / "99").mkdir(parents=True)  # listed, but its maps is gone: the process exited
    (proc / "self").mkdir()  # not a pid
    (proc / "100").mkdir()
    (proc / "100" / "maps").write_text(_maps_line(Path("/dev/shm/fastrtps_port7004")) + "ffff 0 0 0 0\n")
    assert mapped_paths(proc) == ({"/dev/shm/fastrtps_port7004"}, True)


def test_the_proc_scan_is_skipped_without_candidates(tmp_path: Path) -> None:
    shm = _shm(tmp_path, "fastrtps_port7004", "fastrtps_port7004_el", "sem.fastrtps_port7004_mutex")

    def no_scan() -> tuple[set[str], bool]:
        raise AssertionError("/proc read with nothing to remove")

    assert remove_orphan_ports(shm, mapped=no_scan) == []
    assert remove_orphan_ports(tmp_path / "missing", mapped=no_scan) == []
