"""Where numba may cache the compiled kernels: a fallback for read-only installs.

The kernels are compiled with ``cache=True``. Numba keeps the cache beside the source
(``__pycache__``) or, where that is not writable, in the user's cache directory
(``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``). When neither can be written (a
read-only install with an unwritable ``HOME``: a container, a system package, CI) the
decorator itself fails at import with ``cannot cache function 'sincos'``. Before any
kernel is compiled, :func:`ensure_cache_dir` then points ``NUMBA_CACHE_DIR`` at a
directory of our own under the system's temporary directory.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
# the package directories that hold @njit(cache=True) functions
KERNEL_DIRS = (PACKAGE, PACKAGE / "filters", PACKAGE / "emulator", PACKAGE / "tuning", PACKAGE / "scoring")


def _can_write_in(directory: Path) -> bool:
    """Whether a file can be created in ``directory`` (made if missing), as numba's
    locators check it."""
    if directory.is_dir() and os.access(directory, os.W_OK | os.X_OK):
        return True  # access() also refuses a read-only file system
    import tempfile  # here, not at the top: every start-up runs this check, and access() settles most

    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
        return True
    except OSError:
        return False


def _user_cache_dir() -> Path | None:
    """The user-wide cache directory numba falls back to (None: no usable home)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "numba"
    home = os.path.expanduser("~")
    return None if home == "~" else Path(home) / ".cache" / "numba"


def fallback_dir() -> Path:
    """The temporary cache directory yawtune uses when numba has none (one per user)."""
    import tempfile

    uid = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"yawtune-numba-cache-{uid}"


def ensure_cache_dir() -> Path | None:
    """Set ``NUMBA_CACHE_DIR`` to :func:`fallback_dir` when numba could cache neither
    beside the source nor in the user's cache directory; returns it, or None when
    nothing needed changing (or the user chose a directory)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    if all(_can_write_in(d / "__pycache__") for d in KERNEL_DIRS):
        return None
    user = _user_cache_dir()
    if user is not None and _can_write_in(user):
        return None
    target = fallback_dir()
    if not _can_write_in(target):
        return None  # nowhere at all: numba will say so itself
    os.environ["NUMBA_CACHE_DIR"] = str(target)
    if "numba" in sys.modules:  # numba read its configuration already: tell it too
        from numba.core import config

        config.CACHE_DIR = str(target)
    return target
