# Progress of the path planner, published on `planner_status` (transient local).

uint8 STATE_IDLE = 0         # planned and validated, waiting for start
uint8 STATE_RUNNING = 1      # streaming references
uint8 STATE_DONE = 2         # the last sample has been streamed; the reference holds the last pose
uint8 STATE_FAILED = 3       # the path was rejected by validation; nothing is streamed

std_msgs/Header header
uint8 state
string path_name             # e.g. "square"
uint32 sample                # index of the last reference streamed
uint32 total_samples         # number of samples in the whole path
float64 duration             # planned duration of the path [s]
string message               # human readable detail (validation error when FAILED)
