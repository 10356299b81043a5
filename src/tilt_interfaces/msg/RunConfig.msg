# The configuration of one run (case, seed, options), as JSON, for the run recorder
# (topic `run_config`, one message at the start of a run).

std_msgs/Header header        # stamp: time the run started (ROS time); frame_id unused
string json                   # JSON object: case, seed, options, versions (units inside as keys say)
