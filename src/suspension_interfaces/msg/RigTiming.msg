# Timing of the plant's loop, published once per step.
std_msgs/Header header
uint64 step                  # sample index k
string mode                  # lockstep | realtime
float64 nominal_period       # 1 / rate_hz [s]
float64 period               # measured wall-clock time since the previous step [s]
float64 jitter               # period - nominal_period [s] (realtime mode; informative in lockstep)
float64 command_latency      # wall time from publishing state k to receiving its command [s]; NaN if none
uint64 late_commands         # cumulative steps whose command did not arrive by the deadline
uint64 rejected_commands     # cumulative commands rejected (non-finite, stale, wrong step)
