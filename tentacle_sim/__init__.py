"""tentacle_sim: MuJoCo simulation of magnetically actuated, fibre-reinforced soft tentacles."""

import os as _os

# The matrices here are small (a few hundred rows): BLAS threads only fight each other and the
# other core. Set before numpy loads; a user who imported numpy first keeps their own setting.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
