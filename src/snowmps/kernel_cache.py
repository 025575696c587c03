"""Where numba keeps the compiled kernels: one folder per content of the package's source.

numba's on-disk cache (``cache=True``) checks each kernel against the source file that
defines it, and against nothing else: a kernel compiled into a cache keeps the code of every
kernel it calls or inlines from other modules, and a later change to one of those (say
``physics/walls.wall_factor``, inlined into ``physics/viscosity.py``, ``stress.py`` and
``rheology.py``) leaves the callers' cached machine code as it was. It happened in CI: a
cache kept from an earlier run gave the Coulomb bed's particle walls the old no-slip wall
factor, and a frictionless block on 34 deg accelerated at 0.84 m/s^2 instead of
g sin(theta) = 5.49 m/s^2, while a clean install passed. A user upgrading snowmps over an
old cache would get the same silently wrong physics.

So the package points numba at a folder named for a hash of all its own ``.py`` files,
``<root>/kernels-<version>-<hash>``: any change to any source file starts a fresh cache.
``<root>`` is ``$SNOWMPS_KERNEL_CACHE``, else the folder a user gave numba in
``NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/snowmps`` (``~/.cache/snowmps``), else, where
none of those is writable, ``<tmp>/snowmps-<user>``. The choice goes into the environment,
so worker processes (Dask ensembles) share it. Folders of other versions beyond the
:data:`KEEP` most recently used are deleted.
"""

from __future__ import annotations

import getpass
import hashlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

PREFIX = "kernels-"
KEEP = 3  # other source versions' folders kept beside the current one


def source_key(package: Path) -> str:
    """A hash of the names and contents of every ``.py`` file under ``package``."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
        return True
    except OSError:
        return False


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # a uid with no name (containers)
        return str(os.getuid())


def cache_root(environ) -> Path:
    """The folder that holds the ``kernels-*`` folders (module docstring)."""
    if environ.get("SNOWMPS_KERNEL_CACHE"):
        return Path(environ["SNOWMPS_KERNEL_CACHE"])
    if environ.get("NUMBA_CACHE_DIR"):
        given = Path(environ["NUMBA_CACHE_DIR"])
        # a parent process of snowmps (this or another version) set it to its own folder
        return given.parent if given.name.startswith(PREFIX) else given
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "snowmps"


def prune(root: Path, current: Path, keep: int = KEEP) -> None:
    """Delete the ``kernels-*`` folders under ``root`` other than ``current`` and the ``keep``
    most recently modified."""
    def used(path):  # another process may delete a folder meanwhile
        try:
            return path.stat().st_mtime
        except OSError:
            return 0.0

    try:
        others = [p for p in root.iterdir()
                  if p.name.startswith(PREFIX) and p.is_dir() and p != current]
    except OSError:
        return
    others.sort(key=used, reverse=True)
    for old in others[keep:]:
        shutil.rmtree(old, ignore_errors=True)


def configure(version: str, environ=os.environ) -> Path:
    """Point numba's cache at this source's folder (set before any kernel is defined)."""
    key = f"{PREFIX}{version}-{source_key(Path(__file__).parent)}"
    root = cache_root(environ)
    folder = root / key
    if not _writable(folder):
        root = Path(tempfile.gettempdir()) / f"snowmps-{_user()}"
        folder = root / key
    environ["NUMBA_CACHE_DIR"] = str(folder)
    try:
        os.utime(folder)  # the most recently used (prune)
    except OSError:
        pass
    prune(root, folder)
    if "numba" in sys.modules:  # it read the environment on import: have it read it again
        from numba.core import config
        config.reload_config()
    return folder
