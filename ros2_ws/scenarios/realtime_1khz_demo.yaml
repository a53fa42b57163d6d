# Real-time demo: the plant is paced by the wall clock at 1 kHz, as a hardware rig would be.
# Each period the plant publishes its state and waits up to deadline_fraction of the period for
# the command answering it; a later command is replaced by the previous one (counted in
# /plant/timing late_commands). The paper's gains are not stable in a 1 kHz loop (spec section
# 10), so the controller runs the rig_1khz gain set. The deadline is 0.9 of the period: on the
# shared 2-core VM this was measured on, waking an idle process costs a few hundred microseconds,
# and the command of a 1 kHz loop paced by the wall clock arrives after a median of about 0.5 ms
# (docs/nodes.md, "Measured figures"); the integration after the deadline takes about 65 us.
# Run it with the launcher's process_tuning="realtime" (plant and controller on SCHED_FIFO where
# the OS allows it; benchmarks/bench_graph.py does by default): late commands drop 4-13-fold
# on that VM, to 0.8-2.4 % in 60 s runs (docs/nodes.md, "Realtime tuning"). Without privileges
# nothing changes.
rig:
  description: "1 kHz real-time loop, I&I with the rig_1khz gains, paper bump, 10 s"
/**:
  ros__parameters:
    rate_hz: 1000.0
    duration: 10.0
road_node:
  ros__parameters:
    profile: bump
    bump:
      amplitude: 0.04    # [m]
      start: 0.5         # [s]
      duration: 0.25     # [s]
plant_node:
  ros__parameters:
    mode: realtime
    substeps: 10
    deadline_fraction: 0.9   # wait up to 0.9 ms for the command of the current state
    fallback_command: hold
controller_node:
  ros__parameters:
    controller: ii
    gain_set: rig_1khz
