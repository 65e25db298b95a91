# Raw per-fibre lambda input for the simulator: the threshold length of the stretch reflex
# (lambda model, Sanguineti et al. 1998 Sec. I.C) of each macro-fibre. It bypasses the
# command basis; the simulator uses it instead of the commands while it is fresh.

# stamp: time the lambdas apply from (simulation time when /clock is used).
std_msgs/Header header

# Names of the macro-fibres, e.g. "GG1" (same order as lambda_m) [-].
string[] fibre_names
# Threshold length lambda of each fibre [m], same order as fibre_names.
float64[] lambda_m
