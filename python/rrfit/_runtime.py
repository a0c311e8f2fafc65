"""Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" when the
variable is missing (ssh, docker, cron): like the CLI, give the process a private one."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile


def ensure_runtime_dir() -> None:
    d = os.environ.get("XDG_RUNTIME_DIR")
    if d and os.path.isdir(d):
        return
    made = tempfile.mkdtemp(prefix="rrfit-xdg-")  # mode 0700, as the XDG spec asks
    os.environ["XDG_RUNTIME_DIR"] = made
    atexit.register(shutil.rmtree, made, ignore_errors=True)
