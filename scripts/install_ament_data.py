"""Give editable ament_python packages in a venv the same layout colcon gives them on a ROS install.

An editable pip install (PEP 660) puts the modules and the console scripts in place but ignores
``data_files``, so the ament index markers, ``share/<pkg>/package.xml`` and the launch/scenario
files would be missing and ``ament_index_python`` would not find the packages. This script reads each
package's ``setup.py`` (without running setuptools) and symlinks every data file into the prefix,
plus ``lib/<pkg>/<executable>`` -> ``bin/<executable>`` as ``ros2 run`` expects.

Usage: python scripts/install_ament_data.py PREFIX PACKAGE_DIR [PACKAGE_DIR ...]
"""

from __future__ import annotations

import os
import runpy
import sys
from pathlib import Path
from typing import Any
from unittest import mock


def read_setup_kwargs(package_dir: Path) -> dict[str, Any]:
    """Run ``package_dir/setup.py`` with ``setuptools.setup`` replaced, return the keyword arguments."""
    setup_py = package_dir / "setup.py"
    if not setup_py.is_file():
        raise FileNotFoundError(f"{setup_py}: no setup.py (is {package_dir} an ament_python package?)")
    captured: list[dict[str, Any]] = []
    previous_cwd = Path.cwd()
    # setup.py globs relative to its own directory, as colcon and pip run it.
    os.chdir(package_dir)
    try:
        with mock.patch("setuptools.setup", side_effect=lambda **kw: captured.append(kw)):
            runpy.run_path(str(setup_py), run_name="__main__")
    finally:
        os.chdir(previous_cwd)
    if len(captured) != 1:
        raise RuntimeError(f"{setup_py}: expected exactly one setup() call, got {len(captured)}")
    return captured[0]


def console_scripts(kwargs: dict[str, Any]) -> dict[str, str]:
    """Map executable name -> ``module:function`` from the ``console_scripts`` entry points."""
    entries = kwargs.get("entry_points", {}).get("console_scripts", [])
    scripts: dict[str, str] = {}
    for entry in entries:
        name, sep, target = entry.partition("=")
        if not sep:
            raise ValueError(f"console_scripts entry {entry!r} is not 'name = module:function'")
        scripts[name.strip()] = target.strip()
    return scripts


def _replace_with_symlink(link: Path, target: Path) -> None:
    link.parent.mkdir(parents=True, exist_ok=True)
    if link.is_symlink() or link.exists():
        if link.is_symlink() and Path(os.readlink(link)) == target:
            return
        link.unlink()
    link.symlink_to(target)


def install_package(package_dir: Path, prefix: Path) -> list[Path]:
    """Symlink the data files and executables of one package into ``prefix``; return the links made."""
    package_dir = package_dir.resolve()
    kwargs = read_setup_kwargs(package_dir)
    name = kwargs["name"]
    links: list[Path] = []
    for destination, files in kwargs.get("data_files", []):
        dest_dir = prefix / destination
        # Links to files that were removed from the package since the last run would dangle.
        if dest_dir.is_dir():
            for old in dest_dir.iterdir():
                if old.is_symlink() and not old.exists():
                    old.unlink()
        for relative in files:
            source = (package_dir / relative).resolve()
            if not source.is_file():
                raise FileNotFoundError(f"{name}: data file {relative} listed in setup.py does not exist")
            link = dest_dir / source.name
            _replace_with_symlink(link, source)
            links.append(link)
    for executable in console_scripts(kwargs):
        script = prefix / "bin" / executable
        if not script.is_file():
            raise FileNotFoundError(f"{name}: console script {script} missing (did pip install -e run?)")
        link = prefix / "lib" / name / executable
        _replace_with_symlink(link, script)
        links.append(link)
    return links


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    prefix = Path(argv[0]).resolve()
    for package in argv[1:]:
        links = install_package(Path(package), prefix)
        print(f"  {Path(package).name}: {len(links)} data files and executables linked into {prefix}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
