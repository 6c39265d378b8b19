"""What several test files share: a load step scenario and the normalised RMS error."""

import numpy as np

# a 1.5 N*m load step at 0.2 s, no tissue events: the observer's step response
STEP = ["sim.t_end=2.0", "load.t=[0.0, 0.2, 0.2]", "load.value=[0.0, 0.0, 1.5]", "tissue.t=[]",
        "tissue.kind=[]"]  # fmt: skip


def nrms(a, b, centred: bool = False):
    """RMS of a - b over the RMS of b (``centred``: over b's swing, its standard deviation)."""
    scale = b - np.mean(b) if centred else b
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(scale**2))


def cortex(sigma: float, t_end: float, seed: int = 0):
    """0.5 s of soft tissue (below the floor), then a cortex at 20 mN*m whose level varies by
    ``sigma`` (white, relative), sampled at 1 ms."""
    t = np.arange(0.0, t_end, 1e-3)
    noise = np.random.default_rng(seed).standard_normal(len(t))
    return t, np.where(t < 0.5, 0.001, 0.02 * (1.0 + sigma * noise))
