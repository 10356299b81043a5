# One batch answered by the model node; published on `model_batches` for every
# successful EvaluateModel answer (the run recorder logs these as the truth record).
# Matrices are row-major: element (i, j) is at index i * cols + j.

std_msgs/Header header        # stamp: time the answer was sent (ROS time); frame_id unused
string plant                  # plant or case name that answered (e.g. "peaks", "xv15")
string[] input_names          # d input column names, in column order
string[] input_units          # d input units (SI, e.g. "m/s", "rad"; "-" = dimensionless)
uint32 rows                   # N, number of points in the batch
uint32 cols                   # d, number of input columns
float64[] inputs              # N x d row-major inputs, in input_units
string[] output_names         # k output column names, in column order
string[] output_units         # k output units (e.g. "rad/s^2"; "-" = dimensionless)
uint32 output_cols            # k, number of output columns
float64[] outputs             # N x k row-major outputs, in output_units; NaN where ok[i] is false
bool[] ok                     # N per-point status: false = no finite answer for that point
float64 eval_time             # s, wall-clock time the plant took for this batch
