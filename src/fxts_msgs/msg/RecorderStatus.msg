# Where the recording of a run stands: fxts_recorder publishes it on fxts/recorder_status
# (reliable, TRANSIENT_LOCAL, depth 1: a subscriber that comes late gets the newest), at every
# change of state and about ten times a second while it records. The launcher waits for READY
# before it starts the other nodes, shows the progress from it and reads the counts at DONE.

uint8 STATE_READY=1       # the bag is open and the known topics are subscribed: the graph may start
uint8 STATE_RECORDING=2   # messages are being written
uint8 STATE_DRAINING=3    # stopping: taking what the nodes still deliver (final diagnostics, owed messages)
uint8 STATE_DONE=4        # the bag is finalised (summary section and statistics written)

std_msgs/Header header    # stamp: the recorder's wall clock (system time) when it made this status
uint8 state               # one of STATE_*
float64 elapsed_s         # seconds since the recorder started, by its monotonic clock (for rates)
int64 clock_ns            # the newest simulated time recorded on /clock [ns]; -1: none yet
uint64 messages           # messages written to the bag so far
string[] topics           # the topics recorded so far ...
uint64[] counts           # ... and how many messages each (same order)
string[] final_nodes      # nodes (full names) whose final /diagnostics the bag holds
string[] complete_nodes   # nodes whose publish counts are complete: finished, or deactivated
uint64 other_namespaces   # messages on shared topics from another namespace's nodes (not recorded)
string live_view          # the live view's ws:// address; empty: no live view
string bag                # the MCAP file being written
