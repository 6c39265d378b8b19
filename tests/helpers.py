"""What several test files share: a load step scenario and the normalised RMS error."""

import numpy as np

# a 1.5 N*m load step at 0.2 s, no tissue events: the observer's step response
STEP = ["sim.t_end=2.0", "load.t=[0.0, 0.2, 0.2]", "load.value=[0.0, 0.0, 1.5]", "tissue.t=[]",
        "tissue.kind=[]"]  # fmt: skip


def nrms(a, b):
    """RMS of a - b over the RMS of b."""
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2))
