# State of the tongue's finite-element mesh (Sanguineti et al. 1998, Sec. I.A): positions,
# velocities and palate contact forces of its rows x cols nodes, model frame (x anterior,
# y superior, metres).
#
# Node ordering, row-major as in vocaltract.geometry: node (r, c) is element i = r * cols + c
# of every array, with r = 0 .. rows-1 from the floor of the tongue (r = 0, from the hyoid
# to the inner symphysis) up to the upper tongue surface (r = rows-1), and c = 0 .. cols-1
# from back (tongue root) to front (tongue tip). Every array has rows * cols elements.

# stamp: simulation time of this state. frame_id: model frame name ("vocaltract").
std_msgs/Header header

# Number of node rows and columns of the mesh [1] (6 x 8 in the paper).
uint32 rows
uint32 cols

# Node positions [m].
float64[] x
float64[] y
# Node velocities [m/s].
float64[] vx
float64[] vy

# Palate contact force on each node, magnitude of the normal (frictionless) elastic
# reaction [N]; 0 for nodes not in contact.
float64[] contact_force
