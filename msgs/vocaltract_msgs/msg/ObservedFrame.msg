# One observed frame of a stream for the fitter's live inversion (topic observed_frame): the
# fields of a FitFrame request, stamped. The fitter fits the newest frame it has, warm from
# its last fit, and publishes the answer on fitted_frame. Model frame: x anterior, y
# superior, metres.

# stamp: time of the observed frame (copied into the FittedFrame and its states).
std_msgs/Header header

# Observed upper tongue contour [m], model frame, ordered back (root) to front (tip);
# x and y have the same length (at least 5 points).
float64[] contour_x
float64[] contour_y

# Observed tongue-surface points [m], model frame (EMA coils, x-ray microbeam pellets, tracked
# ultrasound points), instead of a contour: point_x[i], point_y[i] of point_names[i]. When
# point_names is not empty, contour_x and contour_y must be empty. Each point is a material
# point of the tongue's upper surface; a stream's first fit finds where, the next hold it.
string[] point_names
float64[] point_x
float64[] point_y

# Lower incisor tip MN [m] (z ignored); used only when mn_observed is true.
bool mn_observed
geometry_msgs/Point mn

# Jaw pose: condyle abscissa [m] and rotation [rad]; used only when jaw_observed is true.
bool jaw_observed
float64 jaw_x0
float64 jaw_rotation

# Hyoid pose: position [m] and angle [rad]; used only when hyoid_observed is true.
bool hyoid_observed
float64 hyoid_x
float64 hyoid_y
float64 hyoid_angle

# Larynx height [m]; used only when larynx_observed is true.
bool larynx_observed
float64 larynx_height

# Cost minimised: "cocontraction" (eq. 3, the paper's choice) or "force". Empty means
# "cocontraction" [-].
string cost
