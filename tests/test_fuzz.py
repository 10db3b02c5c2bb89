"""Fuzzed inputs (issue 14): only PolyrouteErrors come out of any surface, each case in bounded
time, and ``plan --batch`` answers every line.

The inputs are those of ``tests/fuzz_corpus.py``: one of each class that once escaped (the
corpus), and a few hundred mutations per surface drawn by hypothesis. ``benchmarks/fuzz_inputs.py``
runs ten thousand per surface.
"""

from __future__ import annotations

import io
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
from pathlib import Path

import fuzz_corpus
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import polyroute.cli as cli
from polyroute.cable_files import MAX_POINTS
from polyroute.decomposition import decompose
from polyroute.encoding import EncodeOptions, encode, read_cable
from polyroute.errors import (
    DecompositionError,
    EncodingError,
    PolyrouteError,
    RoutingError,
    SceneError,
)
from polyroute.routing import plan_route
from polyroute.scene import load_scene, scene_from_dict

#: Bound on one case [s]. The slowest fuzzed case measured takes ~1 s on the 2-core CI machine
#: (a 2,000,000-point cable refused, a scene of 5,000 fixtures refused); a hang never ends.
CASE_LIMIT_S = 10.0
FUZZ = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)
SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def bounded(call, *args, **kwargs):
    """``call(*args, **kwargs)`` within CASE_LIMIT_S; ``None`` for a PolyrouteError."""
    start = time.perf_counter()
    try:
        return call(*args, **kwargs)
    except PolyrouteError:
        return None
    finally:
        assert time.perf_counter() - start < CASE_LIMIT_S


# --- the scene loader ------------------------------------------------------------------------


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("label", "edit"), fuzz_corpus.SCENE_CORPUS, ids=[c[0] for c in fuzz_corpus.SCENE_CORPUS]
)
def test_scene_corpus_is_refused_with_the_file_and_key(label, edit, tmp_path):
    data = fuzz_corpus.base_scene("nist_board")
    edit(data)
    (tmp_path / "scene.toml").write_text(fuzz_corpus.to_toml(data))
    start = time.perf_counter()
    if label == "sections is odd":
        assert len(load_scene(tmp_path).fixtures) == 13
        return
    with pytest.raises(SceneError) as info:
        load_scene(tmp_path)
    assert time.perf_counter() - start < CASE_LIMIT_S
    message = str(info.value)
    assert message.startswith(str(tmp_path / "scene.toml")), message
    assert any(word in message for word in ("must be", "valid", "budget", "exceed")), message


@pytest.mark.timeout(300)
@FUZZ
@given(seed=SEEDS)
def test_fuzzed_scenes_load_or_raise_scene_errors(seed):
    with tempfile.TemporaryDirectory() as tmp:
        folder = fuzz_corpus.scene_case(random.Random(seed), Path(tmp) / "case")
        scene = bounded(load_scene, folder)
    if scene is not None:
        for fixture in scene.fixtures:
            assert fixture.mesh_board.is_watertight and len(fixture.mesh_board.faces)


@pytest.mark.timeout(300)
@settings(FUZZ, max_examples=40)
@given(seed=SEEDS)
def test_fuzzed_small_scenes_decompose_or_raise(seed):
    from polyroute.decomposition import decompose

    rng = random.Random(seed)
    scene = bounded(scene_from_dict, fuzz_corpus.small_scene(rng))
    if scene is not None:
        backend = rng.choice(["layered", "corners"])
        bounded(decompose, scene, backend=backend, cache=False, time_limit_s=CASE_LIMIT_S / 2)


@pytest.mark.timeout(60)
def test_decompose_stops_at_its_time_limit(tmp_path, monkeypatch):
    import polyroute.decomposition as decomposition

    def forever(*args, **kwargs):
        while True:
            pass

    backend = decomposition._backend
    monkeypatch.setattr(
        decomposition, "_backend", lambda name, options: (forever, *backend(name, options)[1:])
    )
    scene = load_scene("nist_board")
    threads = threading.active_count()
    start = time.perf_counter()
    with pytest.raises(DecompositionError, match=r"did not finish within time_limit_s = 0.5 s"):
        decomposition.decompose(scene, backend="layered", cache_dir=tmp_path, time_limit_s=0.5)
    assert 0.5 <= time.perf_counter() - start < 5.0
    assert list(tmp_path.iterdir()) == []  # nothing cached, not even a temporary file
    assert threading.active_count() == threads  # the timer is gone
    time.sleep(0.1)  # no exception left pending: plain code runs on
    assert sum(range(10)) == 45


# --- cable readers and encode ----------------------------------------------------------------


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("label", "name", "data"),
    fuzz_corpus.CABLE_CORPUS,
    ids=[c[0] for c in fuzz_corpus.CABLE_CORPUS],
)
def test_cable_corpus_is_refused_without_allocating(label, name, data, tmp_path):
    path = tmp_path / name
    try:
        if data is None:
            path.mkdir()
        else:
            path.write_bytes(data)
    except OSError:  # a name too long for this file system: the reader sees the same
        pass
    tracemalloc.start()
    try:
        start = time.perf_counter()
        with pytest.raises(EncodingError) as info:
            read_cable(path)
        assert time.perf_counter() - start < CASE_LIMIT_S
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, f"{label}: {peak / 2**20:.0f} MiB allocated"
    assert path.name[:40] in str(info.value) or name.startswith("c" * 40), str(info.value)


def test_cable_errors_name_their_class(tmp_path):
    corpus = {label: (name, data) for label, name, data in fuzz_corpus.CABLE_CORPUS}
    expected = {
        "npy header claims 10^12 x 3 points": "1,000,000,000,000 points exceed the limit",
        "npy header claims 10^6 x 3, data for 2": "is truncated",
        "npy of booleans": "points of type bool are not numbers",
        "npy version 3": r"format version \(3, 0\)",
        "csv huge integer": "point 0 is not finite",
        "csv unicode digits": "line 2 .* is not a row of 3 numbers",
        "csv underscores": "line 2 '1_0,0,0' is not a row of 3 numbers",
        "json deep nesting": "nested deeper than 8 levels",
        "json huge integer": "an integer of 400 digits",
        "json NaN": "point 0 is not finite",
        "json booleans": r"is not \[x, y, z\] of 3 numbers",
        "a 300-character file name": "the name is too long",
        "a directory": "is a directory",
        "csv one line of 10^6 fields": "line 1 .* is not a row of 3 numbers",
        "csv 3 million empty lines": "3,000,000 lines, more than 2,000,000 rows need",
        "json 7 million values": "7,000,000 JSON values, more than 2,000,000 points",
    }
    for label, fragment in expected.items():
        name, data = corpus[label]
        path = tmp_path / name
        if data is None:
            path.mkdir()
        elif len(name) < 255:
            path.write_bytes(data)
        with pytest.raises(EncodingError, match=fragment):
            read_cable(path)


@pytest.mark.parametrize(("label", "value"), fuzz_corpus.NOT_PATHS, ids=lambda x: str(x))
def test_readers_refuse_what_is_not_a_path(label, value):
    with pytest.raises(EncodingError, match=r"a cable file is a path \(str or os.PathLike\)"):
        read_cable(value)
    with pytest.raises(SceneError, match=r"a scene is a path or a bundled name"):
        load_scene(value)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_cable_file(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("0,0,0\n1,1,1\n")
    path.chmod(0)
    with pytest.raises(EncodingError, match="permission denied"):
        read_cable(path)


@pytest.mark.timeout(300)
@FUZZ
@given(seed=SEEDS)
def test_fuzzed_cable_files_read_or_raise_encoding_errors(seed):
    with tempfile.TemporaryDirectory() as tmp:
        path = fuzz_corpus.cable_case(random.Random(seed), Path(tmp) / "case")
        points = bounded(read_cable, path)
    if points is not None:
        assert points.dtype == np.float64 and points.ndim == 2 and points.shape[1] == 3
        assert 2 <= len(points) <= MAX_POINTS and np.isfinite(points).all()


@pytest.fixture(scope="module")
def nist_graph(cache_dir):
    from polyroute.decomposition import decompose
    from polyroute.graph import build_graph

    scene = load_scene("nist_board")
    return build_graph(decompose(scene, backend="corners", cache_dir=cache_dir), scene)


@pytest.mark.parametrize(("label", "options"), fuzz_corpus.OPTIONS_CORPUS, ids=lambda x: str(x))
def test_options_corpus_is_refused(label, options, nist_graph):
    points = np.array([[-0.25, 0.0, 0.02], [0.25, 0.0, 0.02]])
    with pytest.raises(EncodingError, match=r"must be|samples, above the limit"):
        encode(points, nist_graph, options=EncodeOptions(**options))


def test_huge_cable_is_refused_not_sampled_at_its_ends(nist_graph):
    # length / spacing beyond int64 once overflowed into a 2-sample cable
    points = np.array([[-1e17, 0.0, 0.02], [1e17, 0.0, 0.02]])
    with pytest.raises(EncodingError, match="samples, above the limit of 2000000"):
        encode(points, nist_graph)
    with pytest.raises(EncodingError, match="options must be an EncodeOptions"):
        encode(points, nist_graph, options={"spacing_m": 0.01})


@pytest.mark.parametrize("seconds", fuzz_corpus.BAD_TIME_LIMITS, ids=repr)
def test_bad_time_limits_are_refused(seconds):
    from polyroute.decomposition import decompose

    scene = load_scene("nist_board")
    with pytest.raises(PolyrouteError, match="time_limit_s must be a positive number of seconds"):
        decompose(scene, backend="layered", cache=False, time_limit_s=seconds)


@pytest.mark.timeout(300)
@FUZZ
@given(seed=SEEDS)
def test_fuzzed_points_encode_or_raise(seed, nist_graph):
    rng = random.Random(seed)
    options = fuzz_corpus.encode_options(rng)
    points = fuzz_corpus.points_case(rng)
    configuration = bounded(lambda: encode(points, nist_graph, options=EncodeOptions(**options)))
    if configuration is not None:
        assert all(type(v) is int for v in configuration.vertices)


# --- plan_route ----------------------------------------------------------------------------------


@pytest.mark.parametrize(("label", "current", "goal"), fuzz_corpus.ROUTE_CORPUS, ids=lambda x: x)
def test_route_corpus(label, current, goal):
    if label in ("-1.0", "1e300 in a short sequence"):  # integral floats: documented as accepted
        plan = plan_route(current, goal)
        assert all(type(v) is int for v in plan.current)
        return
    start = time.perf_counter()
    with pytest.raises(RoutingError):
        plan_route(current, goal)
    assert time.perf_counter() - start < CASE_LIMIT_S


ENTRY = st.one_of(
    st.integers(-1, 70),
    st.integers(),
    st.floats(),
    st.booleans(),
    st.none(),
    st.text(max_size=2),
    st.lists(st.integers(0, 3), max_size=2),
)
SEQUENCE = st.lists(st.one_of(st.integers(-1, 70), ENTRY), max_size=80)


@pytest.mark.timeout(300)
@settings(FUZZ, max_examples=300)
@given(current=SEQUENCE, goal=SEQUENCE, tunnels=SEQUENCE, directed=st.booleans())
def test_fuzzed_sequences_plan_or_raise_routing_errors(current, goal, tunnels, directed):
    plan = bounded(plan_route, current, goal, tunnels=tunnels[:5], directed=directed)
    if plan is not None:
        assert all(type(v) is int for v in (*plan.current, *plan.goal))


# --- plan --batch ------------------------------------------------------------------------------


@pytest.fixture
def only_plan(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("plan",))


def run_batch(path: Path, capsys) -> tuple[int, list[dict], str]:
    code = cli.main(["plan", "--batch", str(path)])
    captured = capsys.readouterr()
    return code, [json.loads(row) for row in captured.out.splitlines()], captured.err


VALID = b'{"current": [-1, 1, 2, -1], "goal": [-1, 2, 1, -1], "id": "ok"}'


@pytest.mark.timeout(120)
def test_batch_corpus_every_line_answered_in_order(tmp_path, capsys, only_plan):
    lines = []
    for _, line in fuzz_corpus.BATCH_CORPUS:
        lines += [line, VALID]
    path = tmp_path / "cases.jsonl"
    path.write_bytes(b"\n".join(lines) + b"\n")
    code, out, err = run_batch(path, capsys)
    assert code == 1 and "case(s) failed" in err
    assert [r["line"] for r in out] == list(range(1, len(lines) + 1))
    for (label, _), bad, good in zip(fuzz_corpus.BATCH_CORPUS, out[::2], out[1::2], strict=True):
        if label in ("a bare CR inside", "a lone surrogate"):  # valid JSON, a valid case
            assert bad["cost"] == 0, bad
        else:
            assert "error" in bad and "internal error" not in bad["error"], (label, bad)
        assert good["id"] == "ok" and good["cost"] == 0
    labels = [label for label, _ in fuzz_corpus.BATCH_CORPUS]
    errors = {label: r.get("error", "") for label, r in zip(labels, out[::2], strict=True)}
    assert "nested deeper than 64 levels" in errors["deep nesting"]
    assert "an integer of 5000 digits" in errors["a 5000-digit number"]
    assert "1e+300 is not an integer (no floats, no booleans)" in errors["1e300"]
    assert "-1.0 is not an integer" in errors["-1.0"]
    assert "true is not an integer" in errors["true"]
    assert "longer than 1,048,576 bytes" in errors["a 2 MiB line"]
    assert (
        "over the limit of 100,000,000; raise it with --max-cells" in errors["a 10^5 x 10^5 plan"]
    )
    assert "not UTF-8" in errors["not UTF-8"]
    assert "NaN or Infinity" in errors["NaN id"]
    assert "an empty line holds no case" in errors["an empty line"]
    assert "an empty line holds no case" in errors["a lone CR"]
    assert "a blank line holds no case" in errors["a blank line"]
    assert "not valid JSON" in errors["a form feed"]


def test_batch_cli_strings_and_exit_codes(tmp_path, capsys, only_plan):
    for text in ("1 2.0", "1 True", "1 1e300", "1 1_0", "1 \u0661", "1 -2", "1 99999999999999"):
        assert cli.main(["plan", "--current", text, "--goal", "1"]) == 1
        assert "valid: integers from -1 (outside)" in capsys.readouterr().err
    path = tmp_path / "ok.jsonl"
    path.write_bytes(VALID + b"\n\n  \r\n" + VALID)  # blank lines: an error record each
    code, out, _ = run_batch(path, capsys)
    assert code == 1 and [r["line"] for r in out] == [1, 2, 3, 4]
    assert "an empty line holds no case" in out[1]["error"]
    assert "a blank line holds no case" in out[2]["error"]
    path.write_bytes(VALID + b"\n" + VALID)  # every line a plan: exit 0
    code, out, _ = run_batch(path, capsys)
    assert code == 0 and [r["line"] for r in out] == [1, 2]
    assert cli.main(["plan", "--batch", str(tmp_path)]) == 2  # a directory
    assert cli.main(["plan", "--batch", str(tmp_path / ("x" * 300))]) == 2
    assert "cannot read batch file" in capsys.readouterr().err


def test_batch_from_stdin_matches_the_file(tmp_path, capsys, only_plan, monkeypatch):
    lines = [
        VALID,
        b'{"current": [1],\r"goal": [1]}',
        b'{"current": [1], "goal": [1], "id": "a\rb"}',
    ]
    lines += [b"\r", b"[" * 5000, VALID]
    data = b"\n".join(lines) + b"\n"
    path = tmp_path / "cases.jsonl"
    path.write_bytes(data)
    _, from_file, _ = run_batch(path, capsys)
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))
    assert cli.main(["plan", "--batch", "-"]) == 1
    from_stdin = [json.loads(row) for row in capsys.readouterr().out.splitlines()]
    assert from_stdin == from_file
    assert [r["line"] for r in from_file] == [1, 2, 3, 4, 5, 6]  # split at LF only
    assert from_file[1]["cost"] == 0 and "not valid JSON" in from_file[2]["error"]  # CR inside
    assert "an empty line" in from_file[3]["error"]  # line 4 is a bare CR
    command = [sys.executable, "-m", "polyroute", "plan", "--batch", "-"]
    done = subprocess.run(command, input=data, capture_output=True, timeout=120, check=False)
    assert done.returncode == 1
    assert [json.loads(row) for row in done.stdout.splitlines()] == from_file


@pytest.mark.timeout(300)
@settings(FUZZ, max_examples=60)
@given(seeds=st.lists(SEEDS, min_size=1, max_size=12))
def test_fuzzed_batches_answer_every_line(seeds, only_plan, capsys):
    lines = [fuzz_corpus.batch_line(random.Random(seed)) for seed in seeds]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cases.jsonl"
        path.write_bytes(b"\n".join(lines) + b"\n")
        start = time.perf_counter()
        code, out, _ = run_batch(path, capsys)
        assert time.perf_counter() - start < CASE_LIMIT_S * len(lines)
    assert [r["line"] for r in out] == list(range(1, len(lines) + 1))
    assert not any("internal error" in r.get("error", "") for r in out)
    assert code == (1 if any("error" in r for r in out) else 0)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner),
    max_leaves=8,
)
CASES = st.fixed_dictionaries(
    {"current": JSON_VALUES, "goal": JSON_VALUES},
    optional={"tunnels": JSON_VALUES, "directed": JSON_VALUES, "id": JSON_VALUES},
)


@pytest.mark.timeout(300)
@settings(FUZZ, max_examples=50)
@given(cases=st.lists(st.one_of(CASES, JSON_VALUES), min_size=1, max_size=4))
def test_any_json_line_gets_one_answer(cases, only_plan, capsys):
    lines = [json.dumps(case).encode() for case in cases]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cases.jsonl"
        path.write_bytes(b"\n".join(lines) + b"\n")
        _, out, _ = run_batch(path, capsys)
    assert [r["line"] for r in out] == list(range(1, len(lines) + 1))
    assert not any("internal error" in r.get("error", "") for r in out)


# --- API arguments of the wrong kind ------------------------------------------------------------


def test_api_arguments_of_the_wrong_kind_are_refused(nist_graph, tmp_path):
    """Found by hand beyond the corpus: what used to escape as RuntimeError, TypeError or
    AttributeError."""
    with pytest.raises(SceneError, match="tried it as a path"):
        load_scene("~no-such-user-of-this-machine/scene")  # expanduser raises RuntimeError
    scene = load_scene("nist_board")
    with pytest.raises(DecompositionError, match="cache_dir must be a folder path"):
        decompose(scene, cache_dir=5)
    points = np.column_stack([np.linspace(-0.1, 0.1, 20), np.zeros(20), np.full(20, 0.01)])
    for graph in (None, "nist_board", object()):
        with pytest.raises(EncodingError, match="graph must be a SpatialGraph"):
            encode(points, graph)
    with pytest.raises(RoutingError, match="graph must be a spatial graph"):
        plan_route([1, 2], [2, 1], graph="x")
    for flag in ({"directed": "yes"}, {"reduce_slack": 1}, {"directed": None}):
        with pytest.raises(RoutingError, match="must be True or False"):
            plan_route([1, 2], [2, 1], **flag)
    assert plan_route([1, 2], [2, 1], directed=np.True_).directed
