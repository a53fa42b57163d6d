# Timing of the plant's loop, published once per step.
std_msgs/Header header
string run_id                # the run (PlantState.run_id)
uint64 step                  # sample index k
string mode                  # lockstep | realtime
string timing                # same_period | pipelined
uint32 pipeline_steps        # pipelined: d, the periods between a state and the step its answer takes effect in
float64 nominal_period       # 1 / rate_hz [s]
float64 period               # measured wall-clock time since the previous step [s]
float64 jitter               # period - nominal_period [s] (realtime mode; informative in lockstep)
float64 command_latency      # wall time from publishing state k to receiving its command [s]; NaN if none
uint64 late_commands         # cumulative steps whose command did not arrive by the deadline
uint64 rejected_commands     # cumulative commands rejected (non-finite, stale, wrong step)
uint64 fallback_steps        # cumulative steps on the fallback command (missing, invalid, late past hold_timeout)
uint64 held_steps            # cumulative steps that held an earlier command (late or hold fallback)
uint64 continued_steps       # cumulative late steps that continued the previous command's profile
uint64 clipped_commands      # cumulative steps whose command was clipped to +-command_limit
uint64 road_missing_steps    # cumulative steps without their own road sample (the last height held, rate 0)
bool road_lost               # no road sample for longer than road_timeout: the run is invalid
bool limit_exceeded          # the suspension travel went beyond travel_limit at some step: the run is invalid
bool diverged                # a non-finite or non-physical state was reached: the run stopped, invalid
