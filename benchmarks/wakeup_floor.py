"""The machine's own floor for a 1 kHz loop: how late a process that only sleeps wakes up.

    .venv/bin/python benchmarks/wakeup_floor.py --seconds 60            # SCHED_FIFO 50 if allowed
    .venv/bin/python benchmarks/wakeup_floor.py --seconds 60 --priority 0 --json floor.json

The loop lives in ``rig_runtime.wakeup_floor`` (the main job's realtime section measures the same
floor); this is its command line beside the other benchmarks.
"""

from __future__ import annotations

import sys

from rig_runtime.wakeup_floor import main

if __name__ == "__main__":
    sys.exit(main())
