"""Remove the Fast DDS shared-memory files a killed node leaves behind (pure: no rclpy).

``fastdds shm clean`` removes a port or segment only through its lock file (``_el`` / ``_sl``):
an unlocked lock file means a dead owner. After a SIGKILL, though, /dev/shm also keeps
``fastrtps_port<N>`` with its ``sem.fastrtps_port<N>_mutex`` and no lock file at all: the port's
reader exited cleanly and removed its lock, while the killed peer's reference kept the segment
(reproduced with two rclpy nodes, one of them SIGKILLed). The tool never sees such a pair, so every
run with a killed node would add 52 kB to /dev/shm for good.

``clean_fastdds_shm`` runs the tool, then removes exactly those pairs (``remove_orphan_ports``):
a port file with its mutex, no lock file beside it, and mapped by no live process (/proc/*/maps).
A Fast DDS process opening a port creates the lock file before it maps the segment, so the lock
is checked again right before each removal. Some processes' maps cannot be read (another user's,
or a non-dumpable one such as this VM's init, even for root): so each file must also take a write
lease (``unshared``), which the kernel grants only when no other process has the file open or
mapped. Where leases are unavailable, a pair is removed only if every process's maps were read.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Callable

SHM_DIR = Path("/dev/shm")
PROC_DIR = Path("/proc")
PORT_FILE = re.compile(r"fastrtps_port\d{1,5}")
LOCK_SUFFIXES = ("_el", "_sl")  # the tool's exclusive and shared port locks


def mutex_name(port_name: str) -> str:
    """The port's named mutex, a POSIX semaphore: glibc names its file ``sem.<name>``."""
    return f"sem.{port_name}_mutex"


def mapped_paths(proc_dir: Path = PROC_DIR) -> tuple[set[str], bool]:
    """Every file path a live process maps (from ``proc_dir``/PID/maps), and whether every
    process's maps could be read (False: some file may be mapped by a process not seen)."""
    try:
        pids = [entry for entry in os.scandir(proc_dir) if entry.name.isdigit()]
    except OSError:
        return set(), False
    paths: set[str] = set()
    complete = True
    for entry in pids:
        try:
            with open(os.path.join(entry.path, "maps"), encoding="utf-8", errors="surrogateescape") as maps:
                text = maps.read()
        except (FileNotFoundError, ProcessLookupError):
            continue  # the process exited while we listed /proc: it maps nothing any more
        except OSError:
            complete = False
            continue
        for line in text.splitlines():
            fields = line.split(maxsplit=5)  # address perms offset dev inode [path]
            if len(fields) == 6:
                paths.add(fields[5])
    return paths, complete


def unshared(path: Path) -> bool | None:
    """True when no other process has ``path`` open or mapped (a write lease was granted and given
    back), False when one has, None when that cannot be told (no lease on this file system)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        # An open by another process in the instant we hold the lease signals us: SIGURG, whose
        # default is to ignore, instead of SIGIO, whose default would kill the launcher.
        fcntl.fcntl(fd, fcntl.F_SETSIG, signal.SIGURG)
        fcntl.fcntl(fd, fcntl.F_SETLEASE, fcntl.F_WRLCK)
    except BlockingIOError:
        return False
    except OSError:
        return None
    else:
        fcntl.fcntl(fd, fcntl.F_SETLEASE, fcntl.F_UNLCK)
        return True
    finally:
        os.close(fd)


def remove_orphan_ports(
    shm_dir: Path = SHM_DIR,
    mapped: Callable[[], tuple[set[str], bool]] = mapped_paths,
    probe: Callable[[Path], bool | None] = unshared,
) -> list[str]:
    """Remove every ``fastrtps_port<N>`` + ``sem.fastrtps_port<N>_mutex`` pair in ``shm_dir`` that
    has no ``_el``/``_sl`` lock file and that no process maps; return the names removed. Nothing
    else is touched: a port file without its mutex, a mutex alone, segments, other programs' files."""
    try:
        names = set(os.listdir(shm_dir))
    except OSError:
        return []
    candidates = sorted(
        name for name in names
        if PORT_FILE.fullmatch(name) and mutex_name(name) in names
        and not any(name + suffix in names for suffix in LOCK_SUFFIXES)
    )
    if not candidates:
        return []  # the common case: no /proc scan
    in_use, complete = mapped()
    removed: list[str] = []
    for name in candidates:
        pair = [shm_dir / n for n in (name, mutex_name(name))]
        if any(str(p) in in_use for p in pair):
            continue
        free = [probe(p) for p in pair]
        if False in free or (None in free and not complete):
            continue  # held by a process, or maybe by one whose maps we could not read
        if any(os.path.lexists(shm_dir / (name + suffix)) for suffix in LOCK_SUFFIXES):
            continue  # a participant is opening the port right now (it locks before it maps)
        for p in pair:
            try:
                p.unlink()
            except FileNotFoundError:
                continue  # another cleaner was quicker
            except OSError:
                break  # not ours to remove (sticky /dev/shm): leave the rest as it is
            removed.append(p.name)
    return removed


def fastdds_tool() -> str | None:
    """The ``fastdds`` tool: the venv's (PyPI wheels), else the one on PATH (a ROS install)."""
    candidate = Path(sys.prefix) / "bin" / "fastdds"
    return str(candidate) if candidate.is_file() else shutil.which("fastdds")


def clean_fastdds_shm(shm_dir: Path = SHM_DIR) -> list[str]:
    """``fastdds shm clean`` (where the tool is found), then ``remove_orphan_ports``: the files that
    the processes of a run, killed or not, left in shared memory. Returns the orphans removed."""
    tool = fastdds_tool()
    if tool is not None:
        try:
            subprocess.run([tool, "shm", "clean"], capture_output=True, timeout=30, check=False)
        except subprocess.TimeoutExpired:
            pass  # a stuck tool must not hang the launcher's shutdown; the orphans still go
    return remove_orphan_ports(shm_dir)


def main(argv: list[str] | None = None) -> int:
    """``python -m rig_runtime.shm_cleanup``: by hand, after a kill -9."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m rig_runtime.shm_cleanup",
                                     description=(__doc__ or "").splitlines()[0])
    parser.parse_args(argv)
    orphans = clean_fastdds_shm()
    print(f"removed {len(orphans) // 2} orphaned Fast DDS port(s) besides `fastdds shm clean`'s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
