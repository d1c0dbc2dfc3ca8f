"""Helpers of the install and package tests: the build tree the tested programs come from, and a DESTDIR
install of it (cmake --install, as deploy/cmake/install.cmake describes)."""
import os

import daemon_testlib as lib


def build_dir(args):
    """The CMake build tree holding the tested CLI (the folder above it with a CMakeCache.txt)."""
    folder = os.path.dirname(os.path.abspath(args.cli))
    while folder != os.path.dirname(folder):
        if os.path.exists(os.path.join(folder, "CMakeCache.txt")):
            return folder
        folder = os.path.dirname(folder)
    lib.fail(f"no CMakeCache.txt above {args.cli}")


def read(path):
    lib.check(os.path.isfile(path), f"{path} was not installed")
    with open(path) as f:
        return f.read()
