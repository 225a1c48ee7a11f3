"""The Python package as a ROS package in a prefix (the venv): what ``ros2 run`` and
``ros2 param`` look for on a full ROS 2 install, and what ament_index_python finds here.

    python -m evtol_planner.ros.package install PREFIX

writes ``PREFIX/share/ament_index/resource_index/packages/evtol_planner`` (the ament index
entry), ``PREFIX/share/evtol_planner/package.xml``, the parameter files
``PREFIX/share/evtol_planner/params/{planner,sim}.params.yaml`` (``ros__parameters`` form,
for ``--params-file``) and the executables ``PREFIX/lib/evtol_planner/<console script>``
(links to the project's console scripts in ``PREFIX/bin``). Every file is written atomically."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from evtol_planner.io import atomic_write_text

PACKAGE = "evtol_planner"
ROOT = Path(__file__).resolve().parents[1]      # the evtol_planner package
EXECUTABLES = ("evtol-planner-node", "evtol-sim-node", "evtol-recorder", "evtol-planner")
PARAMS = {"planner": ROOT / "configs" / "ros" / "planner.params.yaml",
          "sim": ROOT / "configs" / "ros" / "sim.params.yaml"}


def package_xml_text() -> str:
    """package.xml beside pyproject.toml (the checkout the project is installed from, editable)."""
    path = ROOT.parent / "package.xml"
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: install from a checkout (make setup)")
    return path.read_text()


def install(prefix) -> list[Path]:
    """The ament index entry, package.xml, parameter files and executables under ``prefix``."""
    prefix = Path(prefix).resolve()
    share = prefix / "share" / PACKAGE
    written = []

    def write(path: Path, text: str):
        atomic_write_text(path, text)
        written.append(path)
    write(prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE, "")
    write(share / "package.xml", package_xml_text())
    for node, path in PARAMS.items():
        write(share / "params" / f"{node}.params.yaml", path.read_text())
    lib = prefix / "lib" / PACKAGE
    lib.mkdir(parents=True, exist_ok=True)
    for name in EXECUTABLES:
        target = prefix / "bin" / name
        if not target.exists():
            raise FileNotFoundError(f"console script {target} not found: install the project into {prefix} first")
        link = lib / name
        tmp = lib / f".{name}.part"
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(os.path.relpath(target, lib))
        os.replace(tmp, link)           # atomic: the old link or the new one
        written.append(link)
    return written


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2 or argv[0] != "install":
        print("usage: python -m evtol_planner.ros.package install PREFIX", file=sys.stderr)
        return 2
    for path in install(argv[1]):
        print(f"installed {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
