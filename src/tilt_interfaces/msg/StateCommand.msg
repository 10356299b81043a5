# In-the-loop request to the surrogate node's inverse model (topic `state_command`):
# "with the aircraft in this state, which controls give the wanted outputs?"
# The node answers each one on `control_command` (ControlCommand, same header stamp).

std_msgs/Header header        # stamp: time of the state; copied into the answer
string[] state_names          # names of the network inputs held at the given values
float64[] state               # their values, in the network's input units (e.g. m/s, rad)
string[] wanted_names         # names of the network outputs to reach (e.g. "q_dot")
float64[] wanted              # their wanted values, in output units (e.g. rad/s^2)
string[] free_inputs          # network inputs the inverse may move (controls, e.g. "delta_lon"); empty = all not in state_names
