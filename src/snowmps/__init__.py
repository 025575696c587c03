"""snowmps: snow avalanches in 3D with the Moving Particle Semi-implicit method.

The model is that of Saito et al. (2012), built on incompressible MPS (Koshizuka & Oka 1996).
"""

import os

# scipy's CG spends its time in small BLAS calls; OpenBLAS threads only add contention there
# (measured while planning: several times slower on a busy 2-core machine).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"

# numba's kernel cache, keyed by the whole source (kernel_cache.py: a cached kernel keeps the
# code it inlined from other modules); before any module defines a kernel
from .kernel_cache import configure as _configure_kernel_cache  # noqa: E402

KERNEL_CACHE = _configure_kernel_cache(__version__)
