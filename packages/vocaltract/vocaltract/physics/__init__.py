"""The physics of the model (paper Sec. I and Appendix): the PB geometry and Maeda's table it
is grounded in (``geometry``, ``maeda``), the plane-strain tongue (``fem``), the jaw, hyoid
and larynx (``bones``), the lambda-model muscles (``muscles``), palate contact (``contact``),
the coupled equations of motion, compiled on one :class:`kernel.Kernel` of arrays (``kernel``):
the kinematics of the configuration (``kinematics``), the mass matrix (``inertia``), the
generalised forces (``motion``), their linearisation (``linearisation``: the Newton matrix)
and the first-order form for reference solvers (``first_order``); the envelope factor of the
Newton matrix (``envelope``), the fixed-step integrator (``integrate``) and the model's one
factory and state owner (``model.Model``).

Imports: only each other and the package's infrastructure (``vocaltract.errors``,
``vocaltract.paths``); nothing here imports the control, inversion, analysis or io parts.
"""
