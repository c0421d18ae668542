"""Kinematic estimator (Sec. 4.1): segmentation, hand and object tracking, TSDF reconstruction.

open3d parallelises ICP and TSDF integration with OpenMP; on a shared machine, busy-waiting OpenMP
threads slow tracking several-fold (measured: 46 vs 10 frames/s on 2 busy cores), and the tracker
is specified for one core. So one OpenMP thread unless the user asked otherwise; this only takes
effect when open3d is first imported after this package.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
