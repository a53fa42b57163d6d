# Real-time demo: the plant is paced by the wall clock at 1 kHz, as a hardware rig would be, and the
# controller runs the paper's own gains, which need 2-10 kHz as a sampled law (docs/results/rate_study).
# Pipelined timing (the realtime default): the command answering the state at t_k takes effect at
# t_(k+1), a declared transport delay of one period, so the controller has a whole period to answer.
# The controller compensates that delay with `profile`: it predicts the state at t_(k+1) with its
# nominal model and sends 10 sub-commands for the period, the law evaluated along the predicted
# trajectory at 10 kHz, which the plant applies substep by substep (docs/controllers.md, "Delay
# compensation"; what it assumes of the hardware is there too). A late command continues its
# predecessor's profile for at most hold_timeout, then 0 V; a controller that misses most of its
# deadlines is cut off by the deadline trip (docs/nodes.md). The late share this reaches depends on
# the machine: benchmarks/bench_graph.py measures it (docs/results/bench_graph).
# It runs with the launcher's realtime process tuning (rig.tuning below: plant and controller on
# SCHED_FIFO where the OS allows it, road at SCHED_FIFO 10, recorder at nice 10); without
# privileges nothing changes. `rig graph run --tuning none` runs it untuned.
rig:
  description: "1 kHz real-time loop, I&I with the paper's gains and profile compensation, paper bump, 10 s"
  tuning: realtime
  # realtime runs tolerate at least this times the machine's OS floor: the share of 1 ms wake-ups
  # of a process that only sleeps at the plant's priority (rig_runtime.wakeup_floor) later than
  # the 0.5 ms a command has at d = 1, measured before the main job's realtime section. No rig is
  # less late than its machine wakes it; 3 is the benchmark's d = 1 target (at most 3x that floor).
  # The tolerance is max(verdict.max_late_share, factor x floor), at most 2 %
  # (suspension_rig.realtime_tolerance), stated beside every run; never set per run.
  late_share_floor_factor: 3.0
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
    timing: pipelined
    pipeline_steps: 1
    substeps: 10
    # the late share a realtime run of this rig tolerates on a machine whose floor allows it (the
    # main job's realtime section runs every paper case with it, or with rig.late_share_floor_factor
    # times the machine's floor where that is larger): a late command continues its predecessor's
    # profile for one period (hold_timeout bounds the hold), and the fidelity bounds judge the run
    # as it happened. 0.1 % is ten times the benchmark's 1 kHz d = 1 target (0.01 %, or 3x the
    # machine's wake-up floor beyond 0.5 ms): reachable where the rig meets its targets
    verdict:
      max_late_share: 0.001
controller_node:
  ros__parameters:
    controller: ii
    gain_set: paper
    compensation: profile
    # the law and the compensator's period compiled (numba, the same commands bit for bit as the
    # Python law): the prediction and the 10 law evaluations of a period cost 74-85 us here against
    # 540-850 us with the Python law (docs/results/bench_compensation)
    law_kernel: compiled
