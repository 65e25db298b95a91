# Motor commands of the model (Sanguineti, Laboissiere & Ostry 1998, Sec. II.D): six
# directions in lambda space found by the factor analysis, plus cocontraction. A command
# amplitude is in units of the standard deviation of its factor score over the fitted
# corpus [1] (dimensionless); 0 is the mean posture.

# stamp: time the commands apply from (simulation time when /clock is used).
std_msgs/Header header

# Jaw rotation command [SD units, 1].
float64 jaw_rotation
# Jaw protrusion command [SD units, 1].
float64 jaw_protrusion
# Larynx height command [SD units, 1].
float64 larynx_height
# Tongue dorsum command [SD units, 1].
float64 tongue_dorsum
# Tongue tip command [SD units, 1].
float64 tongue_tip
# Tongue body command [SD units, 1].
float64 tongue_body

# Cocontraction level, a fraction [1]: 0 = none, 1 = 100 % as defined in the paper (the
# level at which at least one muscle reaches its maximum force f_max).
float64 cocontraction
