"""The plant node's ROS parameters (pure table; the node, the scenario loader and docs use it)."""

from __future__ import annotations

from parameter_schema.spec import ParamSpec
from quarter_car_plant.command_gate import FALLBACK_POLICIES
from quarter_car_plant.deadline_trip import DEFAULT_TRIP_LATE_SHARE, DEFAULT_TRIP_WINDOW
from quarter_car_plant.model_parameter_specs import plant_model_specs
from quarter_car_plant.plant import PLANT_KERNELS
from quarter_car_plant.servovalve import COMMAND_LIMIT
from rig_runtime.common_parameters import (
    pipeline_steps,
    rate_hz,
    run_id,
    startup_observers,
    startup_sample_readers,
    startup_subscribers,
    startup_timeout,
    substeps,
)
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, PLANT_STATE_SAMPLED, PLANT_TIMING, RUN_VERDICT

PLANT_MODES = ("lockstep", "realtime")
TIMINGS = ("auto", "same_period", "pipelined")

PLANT_NODE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "mode", "lockstep", "",
        "lockstep: the plant is the clock and waits for each step's road sample and command "
        "(deterministic); realtime: paced by the wall clock, a command later than the deadline "
        "is replaced by the previous one",
        choices=PLANT_MODES, read_only=True,
    ),
    ParamSpec("timing", "auto", "",
              "same_period: step k integrates with the answer to state k (the plant waits for it: realtime "
              "gives the controller deadline_fraction of a period); pipelined: step k integrates with the "
              "answer to state k - pipeline_steps, a declared transport delay of d whole periods (lockstep "
              "then equals the offline simulator with delay_steps = d); auto: pipelined in realtime, "
              "same_period in lockstep",
              choices=TIMINGS, read_only=True),
    pipeline_steps("pipelined: d, the periods between a state and the step its answer takes effect in",
                   default=1, minimum=1),
    rate_hz("sample rate of the rig timeline, t_k = k / rate_hz"),
    substeps("RK4 substeps per sample"),
    ParamSpec("plant_kernel", "auto", "",
              "who integrates a sample's substeps: python = the pure-Python reference plant; compiled = "
              "one numba call per sample, the same floating-point operations in the same order (the same "
              "states bit for bit, so bags still equal the offline simulator), compiled or loaded from "
              "numba's cache before step 0; auto = compiled where numba is installed, else python",
              choices=PLANT_KERNELS, read_only=True),
    ParamSpec("duration", 3.0, "s", "sim time to run; the node publishes the state at t = duration, exits 0",
              minimum=0.0, exclusive_minimum=True, read_only=True),
    ParamSpec("alpha_scale", 1.0, "1",
              "the plant's alpha = model.alpha * alpha_scale (controllers keep their nominal alpha)",
              minimum=0.0, exclusive_minimum=True, read_only=True),
    ParamSpec("initial_state", (0.0,) * 6, "m, m/s, m, m/s, Pa, m", "x1..x6 at t = 0", length=6,
              read_only=True),
    ParamSpec("command_delay_steps", 0, "samples",
              "extra transport delay d: the integrator holds u_(k-d) over step k (0 V before)",
              minimum=0, maximum=1000, read_only=True),
    ParamSpec("fallback_command", "zero", "",
              "command used instead of a missing or invalid one: zero = 0 V (spool to centre), "
              "hold = the last valid command",
              choices=FALLBACK_POLICIES),
    ParamSpec("command_timeout", 1.0, "s",
              "lockstep: wall time to wait for a step's command or road sample before stepping with "
              "the fallback; the silent node then counts as lost and is not waited for until it "
              "answers again",
              minimum=0.0, exclusive_minimum=True),
    ParamSpec("hold_timeout", 0.005, "s",
              "longest sim time an earlier command is held (a late command, or the hold fallback) "
              "before the safe 0 V; rounded down to whole samples",
              minimum=0.0),
    ParamSpec("command_limit", COMMAND_LIMIT, "V",
              "the servo amplifier's saturation: every command is clipped to +-command_limit before "
              "integration (clipped steps are counted); 1 V drives the spool to its 1 cm stop within "
              "a third of a 1 kHz period",
              minimum=0.0, exclusive_minimum=True, maximum=1.0e3, read_only=True),
    ParamSpec("road_timeout", 0.005, "s",
              "sim time without road samples after which the road counts as lost and the run is invalid "
              "(the plant holds the last height with zero rate meanwhile); rounded down to whole samples",
              minimum=0.0, read_only=True),
    run_id("this run's id, stamped on every message; road and command messages of another run are "
           "foreign traffic (exit 5). Empty: a new random id"),
    ParamSpec("trip.window", DEFAULT_TRIP_WINDOW, "s",
              "realtime: the sliding window of the deadline trip (rounded down to whole samples, at "
              "least one)",
              minimum=0.0, exclusive_minimum=True, read_only=True),
    ParamSpec("trip.late_share", DEFAULT_TRIP_LATE_SHARE, "1",
              "realtime: when more than this share of the commands in trip.window were late, the controller "
              "is cut off: the safe 0 V is latched to the end of the run and the run is invalid (a law fed "
              "mostly stale commands can leave its travel without diverging); 1 disables the trip",
              minimum=0.0, exclusive_minimum=True, maximum=1.0, read_only=True),
    ParamSpec("verdict.max_late_share", 0.0, "1",
              "a valid run has at most this share of late commands (realtime)", minimum=0.0, maximum=1.0),
    ParamSpec("verdict.max_fallback_steps", 0, "steps",
              "a valid run has at most this many steps on the fallback for a missing or invalid command "
              "(late ones count under max_late_share); a fault-injection scenario allows some",
              minimum=0),
    ParamSpec("verdict.allow_limit_exceeded", False, "",
              "a run whose suspension travel went beyond model.travel_limit may still be valid"),
    ParamSpec("deadline_fraction", 0.7, "1",
              "realtime: share of the period to wait for the command answering the current state",
              minimum=0.0, maximum=1.0, exclusive_minimum=True),
    ParamSpec("resend_interval", 0.05, "s",
              "lockstep: re-publish the current state after this wall time without an answer (answers "
              "are matched by step, repeats are harmless)",
              minimum=0.0, exclusive_minimum=True),
    startup_subscribers(2, f"matched subscriptions of {PLANT_STATE} to wait for before step 0 (controller "
                           "and road = 2, 1 with a timer-driven road; one more per recorder or observer); 0 "
                           "starts at once"),
    startup_observers(f"recorders or observers that must also have subscribed to {PLANT_TIMING} and "
                      f"{CLOCK} before step 0 (those topics are not published while nobody subscribes); at "
                      f"the end the plant waits up to 2 s for as many readers of {RUN_VERDICT}"),
    startup_sample_readers(PLANT_STATE_SAMPLED, "step 0"),
    startup_timeout("the other nodes"),
    ParamSpec("startup_settle", 1.0, "s",
              "with startup_observers or startup_sample_readers: wall time to wait after they matched, so "
              "they also match the road's and controller's topics (a recorder rediscovers every 0.5 s)",
              minimum=0.0, read_only=True),
    ParamSpec("clock_lead_in", 20, "steps",
              "realtime: steps 0..clock_lead_in are handshakes as in lockstep (each waits for the answer to "
              "its own state, unpaced) and the wall clock starts after them, so the loop's first paced "
              "periods are not its first exchanges (those run 2-3x slower); 0: the clock starts after "
              "step 0's handshake",
              minimum=0, maximum=100000, read_only=True),
    ParamSpec("progress_interval", 0.5, "s", "sim time between progress lines on stdout",
              minimum=0.0, exclusive_minimum=True),
    ParamSpec("hop_trace_file", "", "",
              "write the kept hop stamps of the critical path (every late step, a sample of the on-time "
              "ones; rig_runtime.hop_trace) to this JSON file at the end of the run; empty: none (the "
              "summary line carries their breakdown either way)", read_only=True),
) + plant_model_specs("model", "plant model")
