"""numba's kernel cache is keyed by the whole package source (snowmps/kernel_cache.py): a
kernel cached with an old version of a function it inlines from another module is never
loaded."""

import os
import shutil
from pathlib import Path

import numba
import snowmps
from snowmps import kernel_cache
from snowmps.physics.walls import wall_gap


def test_kernels_cache_in_the_folder_of_this_source():
    folder = Path(os.environ["NUMBA_CACHE_DIR"])
    assert folder == snowmps.KERNEL_CACHE
    key = kernel_cache.source_key(Path(snowmps.__file__).parent)
    assert folder.name == f"kernels-{snowmps.__version__}-{key}"
    assert numba.config.CACHE_DIR == str(folder)
    assert Path(wall_gap._cache._cache_path).is_relative_to(folder)


def test_any_source_change_gives_a_new_key(tmp_path):
    package = tmp_path / "pkg"
    shutil.copytree(Path(snowmps.__file__).parent, package,
                    ignore=shutil.ignore_patterns("__pycache__", "scenarios"))
    before = kernel_cache.source_key(package)
    assert kernel_cache.source_key(package) == before
    walls = package / "physics" / "walls.py"
    walls.write_text(walls.read_text() + "\n# an edit\n")
    edited = kernel_cache.source_key(package)
    assert edited != before
    (package / "physics" / "new.py").write_text("")
    assert kernel_cache.source_key(package) not in (before, edited)


def test_root_from_the_environment(tmp_path):
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "mine")}
    assert kernel_cache.cache_root(env) == tmp_path / "mine"
    # a worker process inherits the parent's folder: the same root, not a folder inside it
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "mine" / "kernels-0.0.9-abc")}
    assert kernel_cache.cache_root(env) == tmp_path / "mine"
    env["SNOWMPS_KERNEL_CACHE"] = str(tmp_path / "chosen")
    assert kernel_cache.cache_root(env) == tmp_path / "chosen"
    assert kernel_cache.cache_root({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "snowmps"


def test_configure_is_stable_for_workers_and_prunes_old_versions(tmp_path):
    root = tmp_path / "root"
    for age, name in enumerate(["kernels-a", "kernels-b", "kernels-c", "kernels-d", "other"]):
        (root / name).mkdir(parents=True)
        os.utime(root / name, (1e9 - age * 1e6, 1e9 - age * 1e6))
    env = {"SNOWMPS_KERNEL_CACHE": str(root)}
    folder = kernel_cache.configure("9.9", env)
    assert folder.parent == root and env["NUMBA_CACHE_DIR"] == str(folder)
    # the three most recent other versions stay, the oldest goes; foreign folders stay
    assert sorted(p.name for p in root.iterdir()) == sorted(
        ["kernels-a", "kernels-b", "kernels-c", "other", folder.name])
    worker = {"NUMBA_CACHE_DIR": env["NUMBA_CACHE_DIR"]}
    assert kernel_cache.configure("9.9", worker) == folder
