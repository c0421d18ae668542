"""HOIC: physics-based reconstruction of hand-object interaction (Hu et al.), as a pipeline."""

import os

# Headless rendering everywhere (MuJoCo on Mesa EGL works on CPU-only machines); set before
# anything imports mujoco's renderer. A user's own choice (e.g. osmesa) wins.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
