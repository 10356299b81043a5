# Progress of a DPSORK (or baseline) run, published on `optimizer_progress` once per generation.

std_msgs/Header header        # stamp: time of the report (ROS time); frame_id unused
string case_name              # case being run (e.g. "peaks", "vanderpol", "xv15_qdot")
uint32 seed                   # seed of the run (-)
uint32 generation             # generation number, 0 = initial population (-)
float64 elite_fitness         # MSE of the elite pattern's network on the validation grid, (output unit)^2
float64 mean_fitness          # mean MSE over the population this generation, (output unit)^2
string[] input_names          # d names of the pattern columns
string[] input_units          # d units of the pattern columns
uint32 rows                   # N, number of samples in the elite pattern
uint32 cols                   # d, number of inputs per sample
float64[] elite_pattern       # N x d row-major elite sample pattern, in input_units
uint64 evaluations            # fitness evaluations so far (patterns scored: network fit + validation MSE) (-)
float64 wall_time             # s, wall-clock time since the run started
string info_json              # any further per-generation values, as a JSON object ("" = none)
