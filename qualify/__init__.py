"""qualify: qualify flight actuators on a simulated electric load simulator (ELS)."""

import os

# One BLAS thread: the rig's linear algebra is on matrices of a few rows (a sensor filter's
# matrix exponential, the plant's spectral radius), where a second thread only spins, and
# with it a run used two cores for one core's work, so two workers ran no faster than one
# (make bench: 100 runs in 5.0 s on 1 or on 2 workers; 2.3 s on 2 with one thread). Set
# before numpy loads BLAS; a caller's own setting is kept.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

__version__ = "0.1.0"
