"""The paper's analyses and the model's measurements: Sec. II's experiments (``experiments``),
linear stability of postures (``stability``), the Fourier fits of Figs. 8-10
(``spectral``), the scipy BDF reference integrator (``reference``), ``bench sim``
(``bench``) and ``vocaltract compile`` (``compile_kernels``: every kernel the nodes run, into
numba's cache).

Imports: any lower part (``physics``, ``control``, ``acoustics``, ``inversion``), the
infrastructure, and ``vocaltract.io`` (bags read back for the experiments).
"""
