# The plant's verdict on a run, published once when the run ends (/rig/verdict, transient local).
std_msgs/Header header            # stamp: sim time of the last step
string run_id                     # the run judged
bool valid                        # true only if no criterion below was violated
string status                     # done | diverged | interrupted | foreign_traffic
string[] reasons                  # one line per violated criterion (empty when valid)
uint64 steps                      # steps integrated
uint64 expected_steps             # steps the scenario asked for (duration * rate_hz)
uint64 late_commands              # steps whose command was late
uint64 fallback_steps             # steps on the fallback command
uint64 held_steps                 # steps that held an earlier command
uint64 clipped_commands           # steps whose command was clipped to +-command_limit
uint64 road_missing_steps         # steps without their own road sample
uint64 rejected_commands          # commands rejected (non-finite, stale, foreign)
float64 late_share                # late_commands / steps
float64 max_abs_travel            # largest |x1 - x3| seen [m]
bool limit_exceeded               # |x1 - x3| > travel_limit at some step
bool diverged                     # non-finite or non-physical state reached
bool road_lost                    # road samples stopped for longer than road_timeout
