# Internal state of the running controller after computing the command for state_step.
std_msgs/Header header
string run_id                     # the run (PlantState.run_id)
uint64 state_step                 # PlantState.step answered
string controller                 # passive | backstepping | ii | adaptive_ii | adaptive_backstepping
string gain_set                   # named gain set the gains started from
string compensation               # none | predictor | profile (delay compensation of the law)
uint32 pipeline_steps             # d the commands were planned for (0: same period)
float64 filter_state              # nonlinear filter state xb (paper x3-bar) [m]
float64 theta_hat                 # parameter estimate thetahat of theta = alpha A [N/m^3]; nominal theta for non-adaptive laws
string[] error_names              # names of error_coordinates, e.g. z1 z2 z3 z4 or eta1 eta2
float64[] error_coordinates       # the law's error coordinates (units per law, see docs/messages.md)
float64 command                   # the command published [V]
float64 compute_time              # wall time spent in the control law [s]
uint64 law_errors                 # cumulative states on which the law failed (NaN command published)
uint64 skipped_states             # cumulative states never received (the law advanced over them)
