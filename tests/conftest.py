import repro  # noqa: F401  (first, before numpy: it pins numpy's BLAS kernels, repro/__init__.py)
import atexit
import os
import shutil
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
# compiled models kept on disk (repro.sim.models): the suite's own folder, never the user's cache, removed after
os.environ["REPRO_MODEL_CACHE"] = _models = tempfile.mkdtemp(prefix="repro-test-models-")
atexit.register(shutil.rmtree, _models, ignore_errors=True)
