# Servovalve command answering one PlantState (controller contract v1: docs/controller_contract.md).
std_msgs/Header header                 # stamp: the answered state's header.stamp (echo) [s, sim time]
string run_id                          # the answered state's run_id (echo; another run's is foreign traffic)
uint64 state_step                      # the answered state's step (echo)
float64 voltage                        # servovalve command u [V], finite; clipped to +-command_limit (1 V)
string controller                      # name of the law or product that computed it
uint32 pipeline_steps                  # d it was planned for: the plant's d, or 0 = none declared; others are rejected
float64[] profile                      # optional sub-commands [V], one per plant substep of the period it acts in; empty: voltage held
# hop stamps of the critical path, CLOCK_MONOTONIC [ns] of the controller's machine (0: not stamped);
# the plant pairs them with its own (rig_runtime.hop_trace) to say where a late command's time went
int64 state_taken_ns                   # the controller's callback for the state started
int64 law_done_ns                      # the law (and delay compensation) returned
int64 command_sent_ns                  # just before this command was published
