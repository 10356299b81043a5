# The surrogate inverse model's answer to one StateCommand (topic `control_command`).

std_msgs/Header header        # stamp copied from the StateCommand it answers
bool success                  # false if the inverse could not be solved (see error)
string error                  # why it failed ("" on success)
string[] control_names        # names of the free inputs (controls), in order
float64[] controls            # control values, in the network's input units (e.g. rad)
bool[] saturated              # per control: true if held at a bound
string[] wanted_names         # names of the outputs that were asked for
float64[] residual            # per wanted output: achieved - wanted, in output units (e.g. rad/s^2)
