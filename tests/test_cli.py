from __future__ import annotations

import json
import shlex

import pytest

from polyroute.cli import main

CABLES = "meshes/nist_board/cables"


@pytest.fixture(autouse=True)
def _private_cache(cache_dir, monkeypatch):
    monkeypatch.setenv("POLYROUTE_CACHE_DIR", str(cache_dir))
    monkeypatch.chdir(__import__("pathlib").Path(__file__).resolve().parent.parent)


def test_decompose_human_and_json(capsys):
    assert main(["decompose", "nist_board", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "cells" in out and "tunnel cells" in out
    assert main(["decompose", "nist_board", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["schema"] == 1 and doc["backend"] == "corners"
    assert 15 <= len(doc["cells"]) <= 30  # paper scale (the layered backend: 124)
    assert {"u", "v", "area_m2", "centre_m"} <= set(doc["edges"][0])
    assert any(c["is_tunnel"] for c in doc["cells"])
    # corners cells hold the fixture material around their corners: they sum past free space
    assert doc["report"]["cells_hold_fixtures"]
    assert doc["free_volume_m3"] < doc["cell_volume_sum_m3"] <= 0.38 * 0.38 * 0.07 * (1 + 1e-9)
    assert main(["decompose", "nist_board", "--backend", "layered", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cell_volume_sum_m3"] == pytest.approx(doc["free_volume_m3"], rel=1e-6)


def test_encode_json(capsys):
    assert main(["encode", "nist_board", f"{CABLES}/current.csv", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["configuration"][0] == -1 and doc["configuration"][-1] == -1
    assert doc["tunnel_vertices"]
    assert 0.6 < doc["length_m"] < 0.7


def test_route_json_with_robot(capsys):
    # the UR3 in the loop: every executed step is one the arm planned, and the cable followed
    # the arm's own TCP path; a refused move is named and replaced by an alternative
    code = main(
        [
            "route",
            "nist_board",
            f"{CABLES}/current.csv",
            f"{CABLES}/goal.csv",
            "--json",
            "--robot",
            "ur3",
            "--max-moves",
            "2",
            "--quiet",
        ]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    outcome = doc["outcome"]
    assert outcome["simulated"] and outcome["moves"] <= 2
    assert outcome["stopped"] in ("goal reached", "move limit 2 reached") or outcome[
        "stopped"
    ].startswith("the robot could not")
    # each refusal names its step and why: the arm's waypoints, or no gripper can (a push)
    assert all(
        r.startswith("m") and ("waypoint" in r or "no gripper can" in r)
        for r in outcome["robot_refusals"]
    )
    assert [m["step"] for m in doc["robot"]["steps"]] == [s["name"] for s in doc["steps"]]
    assert doc["steps"] or outcome["robot_refusals"]
    for motion in doc["robot"]["steps"]:
        names = [w["name"] for w in motion["waypoints"]]
        assert names[:4] == ["pre_grasp", "grasp", "close", "carry"] and names[-1] == "retreat"
        assert all(w["min_clearance_m"] >= 0 for w in motion["waypoints"])
        assert motion["trajectory"]["duration_s"] > 0


def test_route_to_a_configuration(capsys):
    goal = "-1 10 17 12 9 5 6 4 13 -1"  # the bundled current with bridge 1 left out
    assert main(["route", "nist_board", f"{CABLES}/current.csv", goal, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "total cost" in out and "remove" in out


def test_demo_writes_the_page(tmp_path, capsys):
    html = tmp_path / "demo.html"
    assert main(["demo", "--quiet", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "current" in out and "goal" in out and "route       cost" in out
    assert "waypoints" in out  # the UR3 solved every step
    assert len(out.splitlines()) <= 25  # a short summary; -v and --json give the waypoints
    assert html.is_file() and html.stat().st_size > 10_000


def test_demo_seed_writes_its_cables_and_the_view_hint_works(tmp_path, capsys):
    html = tmp_path / "seeded.html"
    assert main(["demo", "--seed", "5", "--no-robot", "--quiet", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    current, goal = tmp_path / "seeded-current.csv", tmp_path / "seeded-goal.csv"
    assert current.is_file() and goal.is_file()
    hint = next(line for line in out.splitlines() if line.startswith("live viewer"))
    words = shlex.split(hint.removeprefix("live viewer"))
    assert words[:3] == ["polyroute", "view", "nist_board"]
    assert str(current) in words and str(goal) in words
    # the hint, followed (as HTML, not a live server), shows the same cables
    assert main([*words[1:], "--html", str(tmp_path / "view.html"), "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out
    configurations = [line.split()[1:] for line in out.splitlines()[1:3]]
    for path, config in zip((current, goal), configurations, strict=True):
        assert main(["encode", "nist_board", str(path), "--json", "--quiet"]) == 0
        vertices = json.loads(capsys.readouterr().out)["configuration"]
        assert [str(v) for v in vertices] == config[: len(vertices)]


def test_demo_verbose_and_json(tmp_path, capsys):
    html = tmp_path / "d.html"
    assert main(["demo", "--no-robot", "--quiet", "-v", "--html", str(html)]) == 0
    assert "total cost" in capsys.readouterr().out  # the edit table
    assert main(["demo", "--no-robot", "--quiet", "--json", "--html", str(html)]) == 0
    doc = json.loads(capsys.readouterr().out)
    outcome = doc["outcome"]  # the bundled goal needs a tunnel the fingers cannot thread yet
    assert outcome["reached_goal"] == (outcome["stopped"] == "goal reached")
    assert outcome["steps"] == len(doc["steps"]) > 0 and doc["html"] == str(html.resolve())
    assert doc["view_command"].startswith("polyroute view nist_board --cable ")


def test_demo_on_a_scene_without_bundled_cables_draws_them(tmp_path, capsys):
    html = tmp_path / "two.html"
    assert main(["demo", "--scene", "two_level", "--no-robot", "--quiet", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "no bundled cables: drawn with seed 0" in out
    assert (tmp_path / "two-current.csv").is_file()


def test_errors_exit_1_with_a_message(capsys, tmp_path):
    assert main(["decompose", "no_such_scene", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "valid scenes" in err and "tried it as a path" in err
    assert str(tmp_path / "x") in err or main(["decompose", str(tmp_path / "x"), "--quiet"]) == 1
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0.003\n-0.13,0,0.003\n")  # ends inside post_4
    assert main(["encode", "nist_board", str(bad), "--quiet"]) == 1
    assert "post_4" in capsys.readouterr().err
    assert main(["route", "nist_board", f"{CABLES}/current.csv", "-1 9999 -1", "--quiet"]) == 1
    assert "valid" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ("-1 10 17 3 -1", "17 and 3 (positions 3 and 4) are not adjacent"),
        ("-1 65 71 -1", "vertex 65 (position 2) is not in the graph (valid: -1 and 0..22)"),
        ("-1 abc -1", "token 2 ('abc') is not a vertex"),
        ("", "is empty"),
        ("-1 10 10 17 -1", "vertex 10 repeats at positions 2 and 3"),
    ],
)
def test_route_refuses_a_goal_that_is_not_a_walk(capsys, goal, message):
    assert main(["route", "nist_board", f"{CABLES}/current.csv", goal, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("polyroute route: error: ") and message in err


def test_a_missing_scene_path_says_what_was_tried(tmp_path, capsys):
    missing = tmp_path / "nowhere" / "scene.toml"
    assert main(["decompose", str(missing), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"tried it as a path ('{missing}'" in err and "as a bundled name" in err


def test_every_scene_command_takes_the_scene_options():
    from polyroute.cli import build_parser

    parser = build_parser()
    actions = parser._subparsers._group_actions[0].choices  # noqa: SLF001 - argparse internals
    for name in ("decompose", "encode", "route", "view", "demo", "study"):
        flags = {flag for action in actions[name]._actions for flag in action.option_strings}
        assert {"--backend", "--no-cache", "--cache-dir", "--quiet"} <= flags, name


def test_a_closed_pipe_ends_quietly(cache_dir):
    # `polyroute ... | head`: the reader is gone before the output is written
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)
    command = [sys.executable, "-m", "polyroute", "decompose", "nist_board", "--json", "--quiet"]
    env = {**os.environ, "POLYROUTE_CACHE_DIR": str(cache_dir)}
    try:
        result = subprocess.run(
            command, stdout=write, stderr=subprocess.PIPE, text=True, env=env, timeout=120
        )
    finally:
        os.close(write)
    assert result.returncode == 141
    assert "Broken pipe" not in result.stderr and "Traceback" not in result.stderr
