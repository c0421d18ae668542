"""Refinement (Sec. 3.3, 4.1): the trained policy rolled deterministically over a capture's kinematic
sequence, offline (``offline``) and one frame at a time with the tracker (``live``), and the
training-free contact-aware references of the heuristic-physics row (``heuristic``: Hu et al. 2022,
the paper's Table 2 baseline, which training and refinement also follow)."""
