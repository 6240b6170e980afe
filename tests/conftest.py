import atexit
import os
import shutil
import tempfile
import sys
from pathlib import Path

# small dense matrices: BLAS threads only contend (set before numpy is imported anywhere)
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

# compiled models the tests keep (chain.model_cache) go to a folder of this run, not the user's cache
_MODELS = tempfile.mkdtemp(prefix="tentacle_sim_models_")
os.environ.setdefault("TENTACLE_SIM_MODEL_CACHE", _MODELS)
atexit.register(shutil.rmtree, _MODELS, True)

sys.path.insert(0, str(Path(__file__).resolve().parent))
