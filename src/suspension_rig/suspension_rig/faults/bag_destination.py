"""Recording onto a full disk, or onto a destination that turns read-only mid-run."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

from rig_runtime.rig_topics import PLANT_STATE
from suspension_rig.faults.bag_reading import contiguous_from_zero, read_bag, samples_figure
from suspension_rig.faults.processes import rig_cli, ros_environment
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import GraphRun, Session, Watch
from suspension_rig.faults.settings import SUBPROCESS_TIMEOUT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import verdict_text
from suspension_rig.scenario import PLANT_NODE

TINY_TMPFS = "2m"  # the full disk's size
FREE_ROOM = 48 * 1024  # [bytes] left free on it before the run: less than a 1 s run's bag
READ_ONLY_AT = 0.3  # [s] sim time at which the destination turns read-only
EXT4_IMAGE_SIZE = 16 * 1024 * 1024  # [bytes] the read-only fault's file system


def _mount(*args: str) -> str:
    """Run mount/umount/losetup; "" when it worked, else its one line of complaint."""
    done = subprocess.run(list(args), capture_output=True, text=True, timeout=30, check=False)
    if done.returncode == 0:
        return ""
    return (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[0]


def _repair_cli(s: Session, bag: Path, *extra: str) -> tuple[int, list[str]]:
    env = ros_environment(0, s.dir / "ros_log")
    done = subprocess.run(rig_cli("repair", str(bag), *extra), capture_output=True, text=True, env=env,
                          timeout=SUBPROCESS_TIMEOUT, check=False)
    return done.returncode, [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]


def _check_write_error_run(s: Session, run: GraphRun, bag: Path, cause: str, steps: int) -> None:
    """What a run whose destination failed must show: one line naming the file and the cause, an
    orderly stop, an invalid verdict; `rig repair` on the destination one line, `--out` elsewhere
    recovering what was written (rosbags, /plant/state from step 0)."""
    message = str(run.error or "")
    s.figure("launcher said", run.first_line[:160] or "success")
    s.check(f"one line naming the file and the cause ({cause})",
            run.error is not None and cause in run.first_line and ".mcap" in run.first_line
            and "Traceback" not in message,
            run.first_line or "the launcher reported success")
    result = run.result
    killed = [n for n, o in result.nodes.items() if o.killed] if result is not None else ["?"]
    summary = run.summary
    s.check("the run stopped in order (no node killed, the plant's summary written)",
            result is not None and not killed and bool(summary),
            f"killed: {', '.join(killed) or 'none'}; plant summary {'present' if summary else 'missing'}")
    verdict = result.verdict if result is not None else {}
    s.figure("verdict", verdict_text(verdict))
    s.figure("plant", f"step {summary.get('step')} of {steps}, exit {run.exit_code(PLANT_NODE)}")
    s.check("the verdict is invalid and names the write error",
            bool(verdict) and not verdict["valid"] and any(cause in r for r in verdict["reasons"]),
            verdict_text(verdict))
    code, said = _repair_cli(s, bag)
    s.figure("rig repair on the destination", f"exit {code}: {(said or [''])[-1][:120]}")
    s.check("`rig repair` on the destination: one line with the cause, non-zero",
            code != 0 and len(said) == 1 and cause in said[0] and "--out" in said[0],
            f"exit {code}, {len(said)} lines: {' | '.join(said)[:300]}")
    out = s.dir / "repaired"
    code, said = _repair_cli(s, bag, "--out", str(out))
    contents = read_bag(out)
    complete, last = contiguous_from_zero(contents.steps(PLANT_STATE))
    s.figure("rig repair --out", f"exit {code}: {(said or [''])[-1][:120]}")
    s.figure("repaired samples", samples_figure(contents, steps))
    s.value(repair_out_exit=code, repaired_last_state=last, repaired_contiguous=complete,
            launcher_message=run.first_line, verdict_valid=verdict.get("valid"))
    s.check(f"`rig repair --out DIR` recovers what was written (rosbags, {PLANT_STATE} from step 0)",
            code == 0 and contents.readable and complete and last >= 0,
            contents.error or f"exit {code}; {PLANT_STATE} 0..{last}, contiguous {complete}")
    s.row.did = (f"{run.first_line[:120]}; repair --out: {PLANT_STATE} 0..{last}")


def fault_disk_full(settings: FaultSettings) -> FaultRow:
    with Session(DISK_FULL, settings) as s:
        if os.geteuid() != 0:
            s.row.error = "needs root: it mounts a tmpfs"
            return s.row
        tiny = s.dir / "tiny"
        tiny.mkdir()
        problem = _mount("mount", "-t", "tmpfs", "-o", f"size={TINY_TMPFS}", "tmpfs", str(tiny))
        if problem:
            s.row.error = f"could not mount a {TINY_TMPFS} tmpfs: {problem}"
            return s.row
        try:
            room = os.statvfs(tiny)
            (tiny / "filler").write_bytes(b"\0" * max(0, room.f_bavail * room.f_frsize - FREE_ROOM))
            sc = s.scenario()
            run = s.run_graph(sc, Watch(s), record=True, record_dir=tiny / "bag")
            _check_write_error_run(s, run, tiny / "bag", "No space left on device", sc.steps)
        finally:
            problem = _mount("umount", str(tiny))
            s.check("the tmpfs unmounted", not problem, problem or "unmounted")
    return s.row


def fault_read_only_destination(settings: FaultSettings) -> FaultRow:
    with Session(READ_ONLY_DESTINATION, settings) as s:
        if os.geteuid() != 0:
            s.row.error = "needs root: it mounts an ext4 image"
            return s.row
        image, mount_point = s.dir / "ext4.img", s.dir / "ro"
        mount_point.mkdir()
        with image.open("wb") as stream:
            stream.truncate(EXT4_IMAGE_SIZE)
        problem = (_mount("mkfs.ext4", "-q", "-F", str(image))
                   or _mount("mount", "-o", "loop,errors=remount-ro", str(image), str(mount_point)))
        if problem:
            s.row.error = f"could not mount an ext4 image: {problem}"
            return s.row
        try:
            device = subprocess.run(["findmnt", "-n", "-o", "SOURCE", str(mount_point)], capture_output=True,
                                    text=True, check=False).stdout.strip()
            trigger = Path("/sys/fs/ext4") / Path(device).name / "trigger_fs_error"
            watch = Watch(s)

            def turn_read_only(w: Watch) -> None:
                # an ext4 error with errors=remount-ro: the kernel turns the file system read-only
                # under the open bag, as after a failing disk (a remount is refused while it is open)
                trigger.write_text("rig faults: destination read-only\n")
                w.killed["destination"] = (time.time(), w.t)
                s.say(f"injected: {mount_point} read-only at t = {w.t} s")

            watch.when(lambda w: w.t is not None and w.t >= READ_ONLY_AT, turn_read_only)
            sc = s.scenario()
            run = s.run_graph(sc, watch, record=True, record_dir=mount_point / "bag")
            hit = watch.killed.get("destination")
            when = "never: the plant's progress did not reach it" if hit is None else f"at t = {hit[1]:.3f} s"
            s.check(f"fault injected: the destination turned read-only at t >= {READ_ONLY_AT:g} s",
                    hit is not None, when)
            _check_write_error_run(s, run, mount_point / "bag", "Read-only file system", sc.steps)
        finally:
            problem = _mount("umount", str(mount_point))
            s.check("the image unmounted", not problem, problem or "unmounted")
    return s.row


DISK_FULL = Fault(
    "disk_full", "recording onto a full disk",
    "one line naming the file and the cause, the run stopped in order, the verdict invalid; `rig "
    "repair` there says so in one line, `rig repair --out DIR` recovers what was written",
    f"lockstep 1 kHz recorded onto a {TINY_TMPFS} tmpfs filled to {FREE_ROOM // 1024} KiB free (root); "
    "repaired bag read with rosbags", fault_disk_full)


READ_ONLY_DESTINATION = Fault(
    "read_only_destination", "the destination turns read-only mid-run",
    "as for a full disk: one line, an orderly stop, an invalid verdict, `rig repair --out DIR` "
    "recovers what was written",
    f"lockstep 1 kHz recorded onto an ext4 image (errors=remount-ro, root); at t >= {READ_ONLY_AT:g} s "
    "an ext4 error turns it read-only under the open bag", fault_read_only_destination)

MODULE_FAULTS = (DISK_FULL, READ_ONLY_DESTINATION)  # in the matrix's order
