# Quarter-car state at header.stamp (SI units, REP-103: z up; origin = static equilibrium).
# A controller answers each one with a ValveCommand echoing run_id, step and stamp (docs/controller_contract.md).
std_msgs/Header header       # stamp: t_k = step / rate_hz [s, sim time]
string run_id                # the run this state belongs to (nodes of another run reject it)
uint64 step                  # sample index k (t_k = k / rate_hz)
float64 body_position        # x1 [m]
float64 body_velocity        # x2 [m/s]
float64 wheel_position       # x3 [m]
float64 wheel_velocity       # x4 [m/s]
float64 load_pressure        # x5 = P_L [Pa]
float64 spool_position       # x6 = x_v [m]
float64 body_acceleration    # dx2/dt [m/s^2]
float64 suspension_travel    # x1 - x3 [m]
float64 road_height          # r(t_k) [m]
float64 applied_command      # valve command held over the step that ended here [V]
bool spool_on_stop           # |x6| is at the spool hard stop
bool travel_limit_exceeded   # |x1 - x3| beyond the travel limit (reported, not a stop)
bool command_fallback        # the last step used the safe fallback command (none/invalid/late)
bool command_clipped         # the last step's command was clipped to +-command_limit
bool controller_cut_off      # the plant applies the safe 0 V to the end (deadline trip, or a second commander): commands are ignored
