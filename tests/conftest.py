import os
import sys
from pathlib import Path

# small dense matrices: BLAS threads only contend (set before numpy is imported anywhere)
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
