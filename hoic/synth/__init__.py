"""Demo captures with ground truth (the project's own data; the paper recorded its own, Sec. 4): a
procedural or mesh object (``objects``), grasps and a manipulation program (``grasps``, ``grasp_ik``,
``programs``, ``motion``), the physically simulated take (``take``), and its RGBD render through the
camera model with a sensor model (``scene``, ``render``, ``skin``, ``sensor``), written by ``generate``."""
