"""The ``polyroute plan`` subcommand, run in-process through ``polyroute.cli.main``."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import pytest

import polyroute.cli as cli

FIGURE5 = "-1 1 27 28 11 4 1 6 4 15 6 9 -1"
GOAL = "-1 1 27 5 11 4 6 15 9 -1"


@pytest.fixture(autouse=True)
def only_plan(monkeypatch):
    # Other subcommands are written in parallel; register only this one so these tests do not
    # depend on them.
    monkeypatch.setattr(cli, "COMMANDS", ("plan",))


def test_table(capsys):
    assert cli.main(["plan", "--current", FIGURE5, "--goal", GOAL, "--tunnels", "5"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["step", "op", "i", "j", "from", "to", "cost"]
    assert out[4].split() == ["4", "replace", "3", "3", "28", "5", "7"]
    assert out[7].split() == ["7", "remove", "6", "-", "1", "-", "1"]
    assert out[-1].startswith("total cost: 10   reversed: no")


def test_json_is_stable(capsys):
    args = ["plan", "--current=-1,1,2,3,-1", "--goal", "-1 3 2 1 -1", "--json"]
    assert cli.main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result) == ["cost", "reversed", "directed", "current", "goal", "tunnels", "actions"]
    assert result["cost"] == 0 and result["reversed"] is True
    assert result["goal"] == [-1, 1, 2, 3, -1]
    assert result["actions"][0] == {
        "op": "keep", "i": 0, "j": 0, "vertex_from": -1, "vertex_to": -1, "cost": 0
    }  # fmt: skip


def test_directed_and_keep_slack(capsys):
    args = ["plan", "--current", "1 2 1 3", "--goal", "3 1", "--json"]
    assert cli.main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["current"] == [1, 3] and result["cost"] == 0 and result["reversed"]
    assert cli.main([*args, "--directed", "--keep-slack"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["current"] == [1, 2, 1, 3] and result["directed"] and not result["reversed"]
    assert result["cost"] == 3


def test_bad_vertex_is_an_error(capsys):
    assert cli.main(["plan", "--current", "1 x", "--goal", "1"]) == 1
    assert "'x' is not an integer" in capsys.readouterr().err
    assert cli.main(["plan", "--current", "1 -3", "--goal", "1"]) == 1
    assert "below -1" in capsys.readouterr().err


def test_usage_errors(capsys):
    assert cli.main(["plan", "--current", "1"]) == 2
    assert cli.main(["plan", "--batch", "-", "--current", "1"]) == 2
    assert cli.main(["plan", "--batch", "/nonexistent/cases.jsonl"]) == 2
    assert "cannot read batch file" in capsys.readouterr().err


def test_batch(tmp_path, capsys):
    lines = [
        '{"current": [-1, 1, 2, -1], "goal": [-1, 2, 1, -1]}',
        "not json",
        '{"current": [1, NaN], "goal": [1]}',
        "",
        '{"goal": [1], "id": "b"}',
        '{"current": [1, 2.5], "goal": [1]}',
        '{"current": [1, 7, 2], "goal": [1, 2], "tunnels": [7], "directed": true, "id": 3}',
        '{"current": [1], "goal": [1], "directed": "yes"}',
        '{"current": [1], "goal": [1], "tunels": [2]}',
        "[1, 2]",
    ]
    path = tmp_path / "cases.jsonl"
    path.write_text("\n".join(lines) + "\n")
    assert cli.main(["plan", "--batch", str(path)]) == 1
    captured = capsys.readouterr()
    out = [json.loads(x) for x in captured.out.splitlines()]
    assert [r["line"] for r in out] == list(range(1, 11))
    assert out[0]["cost"] == 0 and out[0]["reversed"]
    assert "not valid JSON" in out[1]["error"]
    assert "nan" in out[2]["error"].lower()
    assert "an empty line holds no case; valid: one JSON object per line" in out[3]["error"]
    assert out[4]["id"] == "b" and "missing" in out[4]["error"]
    assert "2.5 is not an integer" in out[5]["error"]
    assert out[6]["id"] == 3 and out[6]["cost"] == 3 and out[6]["tunnels"] == [7]
    assert "true or false" in out[7]["error"]
    assert "unknown key" in out[8]["error"] and "tunnels" in out[8]["error"]
    assert "JSON object" in out[9]["error"]
    assert "8 case(s) failed" in captured.err


def test_batch_all_ok_from_stdin(monkeypatch, capsys):
    cases = "\n".join(json.dumps({"current": [1, 2, 3], "goal": g}) for g in ([1, 3], [3, 2, 1]))
    monkeypatch.setattr("sys.stdin", io.StringIO(cases))
    assert cli.main(["plan", "--batch", "-"]) == 0
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["cost"] for r in out] == [1, 0]


def test_batch_last_line_needs_no_line_feed(monkeypatch, capsys):
    # A final line feed ends the last line; it does not start an empty one.
    for text in ('{"current": [1], "goal": [1]}', '{"current": [1], "goal": [1]}\n'):
        monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(text.encode())))
        assert cli.main(["plan", "--batch", "-"]) == 0
        assert [json.loads(x)["line"] for x in capsys.readouterr().out.splitlines()] == [1]


class _FailingInput(io.RawIOBase):
    """A stdin whose second read fails with an OS error (a disk or pipe failing mid-batch)."""

    def __init__(self) -> None:
        self.reads = 0

    def readline(self, size: int | None = -1) -> bytes:
        self.reads += 1
        if self.reads > 1:
            raise OSError(5, "Input/output error")
        return b'{"current": [1], "goal": [1]}\n'


def test_batch_read_error_and_closed_stdin(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", _FailingInput())
    assert cli.main(["plan", "--batch", "-"]) == 2
    captured = capsys.readouterr()
    assert [json.loads(x)["line"] for x in captured.out.splitlines()] == [1]
    assert "cannot read stdin after line 1: [Errno 5] Input/output error" in captured.err
    monkeypatch.setattr("sys.stdin", None)
    assert cli.main(["plan", "--batch", "-"]) == 2
    assert "cannot read stdin: stdin is closed" in capsys.readouterr().err


def test_usage_errors_of_values(capsys):
    assert cli.main(["plan", "--current=--", "--goal=-1"]) == 1
    assert "--current: no vertices given" in capsys.readouterr().err
    assert cli.main(["plan", "--batch", "-", "--max-cells", "0"]) == 2
    assert cli.main(["plan", "--current", "1", "--goal", "1", "--max-cells", "-5"]) == 2
    assert "--max-cells must be at least 1" in capsys.readouterr().err


def test_batch_into_a_closed_pipe_exits_141(tmp_path):
    # `| head -1`: the reader stops; no traceback and no "cannot read batch file" (was rc 2)
    path = tmp_path / "cases.jsonl"
    path.write_text('{"current": [1, 2, 3], "goal": [3, 2, 1]}\n' * 3000)
    command = [sys.executable, "-m", "polyroute", "plan", "--batch", str(path)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout is not None and process.stderr is not None
    assert json.loads(process.stdout.readline())["line"] == 1
    process.stdout.close()
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141, err
    assert "cannot read" not in err and "Traceback" not in err
