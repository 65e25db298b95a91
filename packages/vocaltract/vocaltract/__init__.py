"""vocaltract: the dynamic biomechanical model of Sanguineti, Laboissiere & Ostry (JASA 1998).

Pure numpy/scipy (numba for hot paths); no ROS anywhere in this package.
"""

__version__ = "0.1.0"
