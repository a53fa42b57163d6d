# Servovalve command answering one PlantState.
std_msgs/Header header                 # stamp: sim time of the state it answers
string run_id                          # the run this command belongs to (PlantState.run_id)
uint64 state_step                      # PlantState.step this command answers
float64 voltage                        # servovalve command u [V] (unit valve gain: 1 V -> 1 m spool)
string controller                      # name of the law that computed it
uint32 pipeline_steps                  # d the controller planned for: it takes effect at step state_step + d (0: same period)
float64[] profile                      # optional intersample commands [V], one per plant substep of that period; empty: voltage held
# hop stamps of the critical path, CLOCK_MONOTONIC [ns] of the controller's machine (0: not stamped);
# the plant pairs them with its own (rig_runtime.hop_trace) to say where a late command's time went
int64 state_taken_ns                   # the controller's callback for the state started
int64 law_done_ns                      # the law (and delay compensation) returned
int64 command_sent_ns                  # just before this command was published
