# The RBF surrogate network the surrogate node has loaded; published on `network`
# (transient-local, so late joiners get it) each time a network file is (re)loaded.
# Enough to rebuild the network: network_json is the complete network file content
# (tilt_surrogate.rbf.RBFNetwork.to_dict() as JSON); the structured fields repeat the
# essentials for tools that do not want to parse it.
# Matrices are row-major: element (i, j) is at index i * cols + j.

std_msgs/Header header        # stamp: load time (ROS time); frame_id unused
string source                 # path of the network file that was loaded
string format_version         # network file format and version (e.g. "tilt-rbf-network/1")
string[] input_names          # d input names, in column order
string[] input_units          # d input units (e.g. "m/s", "rad")
float64[] input_lower         # d lower input bounds, in input_units (normalization: 0)
float64[] input_upper         # d upper input bounds, in input_units (normalization: 1)
string[] output_names         # k output names
string[] output_units         # k output units (e.g. "rad/s^2")
uint32 n_inputs               # d (-)
uint32 n_outputs              # k (-)
uint32 n_neurons              # M, number of hidden (radial basis) neurons (-)
float64 spread                # RBF spread (newrb SPREAD: distance where a basis falls to 0.5), normalized input units
float64 width                 # Gaussian width s of h = exp(-|z - c|^2 / (2 s^2)), normalized input units
float64[] centers             # M x d row-major neuron centers, normalized inputs [0, 1]
float64[] weights             # M x k row-major output-layer weights, in output_units
float64[] bias                # k output biases, in output_units
float64 training_mse          # MSE on the training samples, (output unit)^2
string network_json           # the complete network file (JSON text); "" if not available
