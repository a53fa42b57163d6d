# Road height under the tyre at header.stamp (REP-103: z up, SI units).
std_msgs/Header header
string run_id          # the run this sample belongs to (PlantState.run_id)
uint64 step            # sample index k of the rig's timeline (t_k = k / rate_hz)
float64 height         # road height r [m]
float64 height_rate    # dr/dt [m/s]; the plant holds r(t_k + s) = height + height_rate * s
