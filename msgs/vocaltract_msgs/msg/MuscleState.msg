# State of every muscle macro-fibre under the lambda model (Sanguineti et al. 1998,
# Sec. I.C): A = [l(t-d) - lambda(t) + mu * dl/dt(t-d)]+, force from A through the
# exponential, force-velocity and low-pass stages. All arrays have one element per fibre,
# in the order of fibre_names.

# stamp: simulation time of this state.
std_msgs/Header header

# Macro-fibre names, e.g. "GG1" .. "GG5", "HG1", ..., "ST" [-].
string[] fibre_names
# Name of the muscle each fibre belongs to, e.g. "GG" [-].
string[] muscle_names

# Threshold length lambda of the stretch reflex [m].
float64[] lambda_m
# Fibre length l, the sum of its segment lengths [m].
float64[] length
# Fibre lengthening rate dl/dt (positive when lengthening) [m/s].
float64[] lengthening_rate
# Activation A (a length, the non-negative part above) [m].
float64[] activation
# Active plus passive fibre force, tension positive [N].
float64[] force
