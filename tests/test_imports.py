"""The core stays light, and any import order of polyroute's modules is safe."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

HEAVY = ("coacd", "fcl", "pinocchio", "meshcat", "mujoco", "coal")


def run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )


def test_core_import_loads_no_backend():
    # routing on a synthetic graph needs nothing but numpy
    result = run(
        f"""
        import sys
        import polyroute
        from polyroute.routing import plan_route
        plan = plan_route([-1, 1, 2, 3, -1], [-1, 1, 4, 3, -1], tunnels={{4}})
        assert plan.cost == 5, plan.cost  # replace 2 -> 4: 1 + 2 * min(2, 2)
        loaded = [m for m in {HEAVY!r} + ("trimesh",) if m in sys.modules]
        assert not loaded, loaded
        print("ok")
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_pipeline_modules_load_no_solver_or_viewer():
    # trimesh (used by the scene stage) imports fcl itself when it is installed; the rest stay out
    result = run(
        f"""
        import sys
        import polyroute.scene, polyroute.graph, polyroute.encoding, polyroute.manipulation
        import polyroute.cli
        loaded = [m for m in {HEAVY!r} if m in sys.modules and m != "fcl"]
        assert not loaded, loaded
        print("ok")
        """
    )
    assert result.returncode == 0, result.stderr


def test_coacd_through_polyroute_then_pinocchio_parses_urdf():
    # the trap: coacd loaded before pinocchio breaks pinocchio's URDF parser
    result = run(
        """
        from polyroute.backends import import_coacd
        import_coacd()
        from polyroute.robot import UR3
        robot = UR3()
        print(robot.model.nq)
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("6")


def test_decomposition_then_robot_in_one_process():
    result = run(
        """
        import polyroute
        scene = polyroute.load_scene("two_level")  # has a mesh fixture: CoACD runs
        d = polyroute.decompose(scene, cache=False)
        from polyroute.robot import UR3
        print(len(d.cells), UR3().model.nq)
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[-1] == "6"


def test_foreign_coacd_first_gives_a_clear_error():
    result = run(
        """
        import coacd
        from polyroute.errors import RobotError
        try:
            from polyroute.robot import UR3
            UR3()
        except RobotError as exc:
            print("RobotError:", exc)
        """
    )
    assert "import pinocchio" in result.stdout, result.stdout + result.stderr


@pytest.mark.parametrize(
    ("module", "hint"), [("mujoco", '".[sim]"'), ("meshcat", "pip install -e .`")]
)
def test_a_missing_backend_names_how_to_install_it(monkeypatch, module, hint):
    import importlib

    from polyroute import backends
    from polyroute.errors import BackendMissingError

    real = importlib.import_module

    def refuse(name, *args, **kwargs):
        if name == module:
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", refuse)
    with pytest.raises(BackendMissingError, match="not installed") as info:
        backends._load(module)
    assert hint in str(info.value)


def test_every_error_class_is_exported_at_the_top_level():
    # every PolyrouteError subclass of the package is polyroute.<Name> (in a fresh process:
    # importing the robot stage here would load pinocchio into the test process)
    result = run(
        """
        import importlib, inspect, pkgutil
        import polyroute
        skip = ("polyroute.__main__",)
        missing = []
        for info in pkgutil.walk_packages(polyroute.__path__, "polyroute."):
            if info.name in skip or info.name.startswith("polyroute.cli"):
                continue
            try:
                module = importlib.import_module(info.name)
            except ImportError:  # an optional backend (mujoco, ...) is not installed
                continue
            for name, cls in inspect.getmembers(module, inspect.isclass):
                if not issubclass(cls, polyroute.PolyrouteError) or cls.__module__ != info.name:
                    continue
                if getattr(polyroute, name, None) is not cls or name not in polyroute.__all__:
                    missing.append(f"{info.name}.{name}")
        print(missing)
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]", result.stdout


def test_module_entry_points_answer_help():
    for module in ("polyroute", "polyroute.studies.report"):
        result = subprocess.run(
            [sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120
        )
        assert result.returncode == 0, result.stderr
        assert result.stdout.startswith("usage:"), result.stdout
