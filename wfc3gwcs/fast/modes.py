"""What the kernels' callers pass besides the data: the ``mode`` bits and placeholders.

A leaf: the kernels (:mod:`wfc3gwcs.fast.kernels`) read these as compile-time constants,
their callers pass them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FORWARD_DELTA", "FORWARD_PAIRS", "FORWARD_PLANE", "FORWARD_SKY", "INVERSE_SKY",
           "NO_BOX", "NO_S", "NO_T", "USE_BOX"]

#: ``mode`` bits of :func:`forward` and :func:`inverse`.
USE_BOX = 1          # points outside ``box`` (astropy pixels) get ``fill``
FORWARD_SKY = 2      # forward: continue meta -> tangent -> sky (outputs ra, dec in deg)
FORWARD_PLANE = 4    # forward: continue meta -> another plane through the homography ``t``
FORWARD_DELTA = 8    # forward: output the table values (dxt, dyt) only
FORWARD_PAIRS = 16   # forward, with FORWARD_PLANE: (x, y) pairs into out_a (2 n values)
INVERSE_SKY = 2      # inverse: inputs are (ra, dec) in deg

#: Placeholders for the kernels' optional array arguments: no box, no tangent-plane or sky
#: step.
NO_BOX = np.array([-np.inf, np.inf, -np.inf, np.inf])
NO_T = np.zeros(10)
NO_S = np.zeros(9)
for _a in (NO_BOX, NO_T, NO_S):
    _a.flags.writeable = False
