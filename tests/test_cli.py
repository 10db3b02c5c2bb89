from __future__ import annotations

import json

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
    code = main(
        [
            "route",
            "nist_board",
            f"{CABLES}/current.csv",
            f"{CABLES}/goal.csv",
            "--json",
            "--robot",
            "ur3",
            "--quiet",
        ]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    outcome = doc["outcome"]
    assert outcome["reached_goal"] and outcome["simulated"] and outcome["stopped"] == "goal reached"
    assert outcome["steps"] == len(doc["steps"]) >= outcome["moves"] >= 1
    assert [s["move"] for s in doc["steps"]] == sorted(s["move"] for s in doc["steps"])
    distances = [s["predicted_distance"] for s in doc["steps"]]
    assert distances[0] < doc["plan"]["cost"] and distances[-1] == 0
    assert doc["steps"][-1]["executed"] == outcome["final"]
    assert any(s["tunnel"] for s in doc["steps"])  # the current cable lies under bridge_1
    assert len(doc["robot"]["steps"]) == len(doc["steps"])
    for motion in doc["robot"]["steps"]:
        names = [w["name"] for w in motion["waypoints"]]
        assert names[:4] == ["pre_grasp", "grasp", "close", "lift"]
        assert all(w["min_clearance_m"] >= 0 for w in motion["waypoints"])


def test_route_to_a_configuration(capsys):
    goal = "-1 10 17 12 9 5 6 4 13 -1"  # the bundled current with bridge 1 left out
    assert main(["route", "nist_board", f"{CABLES}/current.csv", goal, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "total cost" in out and "remove" in out


def test_demo_writes_the_page(tmp_path, capsys):
    html = tmp_path / "demo.html"
    assert main(["demo", "--quiet", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "current" in out and "goal" in out and "total cost" in out
    assert "waypoints" in out  # the UR3 solved every step
    assert html.is_file() and html.stat().st_size > 10_000


def test_errors_exit_1_with_a_message(capsys, tmp_path):
    assert main(["decompose", "no_such_scene", "--quiet"]) == 1
    assert "valid scenes" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0.003\n-0.13,0,0.003\n")  # ends inside post_4
    assert main(["encode", "nist_board", str(bad), "--quiet"]) == 1
    assert "post_4" in capsys.readouterr().err
    assert main(["route", "nist_board", f"{CABLES}/current.csv", "-1 9999 -1", "--quiet"]) == 1
    assert "valid" in capsys.readouterr().err
