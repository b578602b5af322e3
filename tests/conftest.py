import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
# compiled models kept on disk (repro.sim.models): the suite's own folder, never the user's cache
os.environ["REPRO_MODEL_CACHE"] = tempfile.mkdtemp(prefix="repro-test-models-")
