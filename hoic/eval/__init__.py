"""Evaluation (Sec. 4.2): the paper's metrics of a trajectory (APE, object IoU, physically plausible
ratio, penetration, hand / object smoothness) and the 3-D errors against ground truth
(``evaluate``, ``metrics``), the scenes they are measured in (``scene``: contacts, penetration SDF,
masks), the results tables (``metrics_table``: Table 2; ``ablation``: Tables 1 and 3; ``table``:
their one writer) and the tracker's accuracy against ground truth (``tracking``)."""
