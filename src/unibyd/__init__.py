"""UniBYD: morphology-adaptive dexterous manipulation learned from human demonstrations."""

import os as _os
import sys as _sys

# Offscreen rendering on a headless Linux machine needs EGL; MuJoCo reads this when it is imported,
# so it is set here, before any UniBYD module imports mujoco. An explicit MUJOCO_GL wins.
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
