# Configuration of the rigid articulators, their rates and the landmark points
# (Sanguineti et al. 1998, Sec. I.A-B and Appendix). Model frame: x anterior, y superior,
# origin at the centre of Maeda's grid, metres.

# stamp: simulation time of this state. frame_id: model frame name ("vocaltract").
std_msgs/Header header

# Jaw: condyle abscissa along the articular surface y = a1*x^3 + a2*x^2 [m].
float64 jaw_x0
# Jaw: orientation alpha_j relative to the occlusal plane [rad].
float64 jaw_rotation
# Hyoid: position of its reference point [m].
float64 hyoid_x
float64 hyoid_y
# Hyoid: orientation [rad] (counter-clockwise positive, x towards y).
float64 hyoid_angle
# Larynx: height of the point mass (vertical position in the model frame) [m].
float64 larynx_height

# Time derivatives of the above.
# Condyle abscissa rate [m/s].
float64 jaw_x0_rate
# Jaw rotation rate [rad/s].
float64 jaw_rotation_rate
# Hyoid velocity [m/s].
float64 hyoid_x_rate
float64 hyoid_y_rate
# Hyoid angular velocity [rad/s].
float64 hyoid_angle_rate
# Larynx vertical velocity [m/s].
float64 larynx_height_rate

# Landmarks [m], model frame (z = 0): mandibular incisor tip (MN), tongue tip (TT),
# tongue blade (TB) and tongue dorsum (TD) nodes of the upper tongue surface.
geometry_msgs/Point mn
geometry_msgs/Point tt
geometry_msgs/Point tb
geometry_msgs/Point td
