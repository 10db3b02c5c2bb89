"""Import guards for the heavy backends (coacd, fcl, pinocchio, meshcat, mujoco).

``import polyroute`` loads none of them. The stage module that needs a backend calls the loader
here, which raises :class:`~polyroute.errors.BackendMissingError` with the install hint when the
package is missing.

Import-order trap: coacd's shared library carries its own libstdc++ symbols; when it is loaded
before pinocchio, pinocchio's URDF parser can no longer read numbers ("Unable to parse component
[0.0] to a double"). :func:`import_coacd` therefore loads pinocchio first whenever pinocchio is
installed, so any order of polyroute imports is safe.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType

from polyroute.errors import BackendMissingError, RobotError

_INSTALL_HINT = {
    "coacd": "coacd",
    "fcl": "python-fcl",
    "pinocchio": "pin",
    "meshcat": "meshcat",
    "mujoco": "mujoco",
    "coal": "pin",
}

#: Backends that come with an extra of polyroute rather than with the core install.
_EXTRA = {"mujoco": "sim"}


def _load(module: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        package = _INSTALL_HINT.get(module, module)
        extra = _EXTRA.get(module)
        origin = (
            f'it comes with the {extra!r} extra: `pip install -e ".[{extra}]"`'
            if extra
            else "it is a dependency of polyroute: `pip install -e .`"
        )
        raise BackendMissingError(
            f"the {module!r} backend is not installed; install it with `pip install {package}` "
            f"({origin})"
        ) from exc


def import_pinocchio() -> ModuleType:
    """Import pinocchio, refusing when coacd was loaded first by someone else.

    Raises:
        RobotError: coacd was imported before pinocchio outside polyroute, which breaks
            pinocchio's URDF parsing in this process.
    """
    if "pinocchio" not in sys.modules and "coacd" in sys.modules:
        raise RobotError(
            "coacd was imported before pinocchio in this process, which breaks pinocchio's URDF "
            "parser (coacd bundles its own libstdc++); import pinocchio (or polyroute.robot) "
            "before coacd, or let polyroute import coacd for you"
        )
    return _load("pinocchio")


def import_coacd() -> ModuleType:
    """Import coacd, loading pinocchio first when it is installed (see module docstring)."""
    if "coacd" not in sys.modules and importlib.util.find_spec("pinocchio") is not None:
        importlib.import_module("pinocchio")
    return _load("coacd")


def import_fcl() -> ModuleType:
    """Import python-fcl."""
    return _load("fcl")


def import_meshcat() -> ModuleType:
    """Import meshcat."""
    return _load("meshcat")


def import_mujoco() -> ModuleType:
    """Import mujoco."""
    return _load("mujoco")
