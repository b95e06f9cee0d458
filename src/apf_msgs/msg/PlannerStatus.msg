# State of the APF planner, published every control tick.
std_msgs/Header header

uint8 IDLE=0          # no target known yet, or paused; commands are zero
uint8 MOVING=1        # driving towards the target
uint8 REACHED=2       # within goal tolerance; one zero command was sent
uint8 TRAPPED=3       # local minimum or oscillation that recovery could not escape
uint8 TARGET_LOST=4   # target not seen for target_timeout_s
uint8 STOPPED=5       # inputs stale, paused or shutting down
uint8 FAULT=6         # invalid input or internal error; see detail
uint8 SEARCHING=7     # no target known: turning in place to find it (issue 12)

uint8 state

# Force model in use (khatib, krogh, sfeir, sun_gauss, sun, robust).
string method

# Forces at the robot, in the header's frame (odom) [force units of the core, per metre].
geometry_msgs/Vector3 attractive
geometry_msgs/Vector3 repulsive
geometry_msgs/Vector3 total

# Distance from the robot to the target [m]; NaN if no target is known.
float32 distance_to_goal

# Obstacles currently held in the world model.
uint32 obstacles_tracked

# Human-readable reason for the state.
string detail
