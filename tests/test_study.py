"""Closed-loop studies: the loop, records and resume, failures as records, Dask, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from polyroute.cli import main  # noqa: E402
from polyroute.encoding import encode  # noqa: E402
from polyroute.errors import EncodingError  # noqa: E402
from polyroute.routing import plan_route  # noqa: E402
from polyroute.studies import StudyError, StudyOptions, read_records, run_study  # noqa: E402
from polyroute.studies import loop as loop_module  # noqa: E402
from polyroute.studies.policies import plain_levenshtein_plan  # noqa: E402
from polyroute.studies.records import TRIALS_FILE, TrialRecord  # noqa: E402
from polyroute.studies.report import main as report_main  # noqa: E402
from polyroute.studies.report import summary_markdown  # noqa: E402
from polyroute.studies.runner import (  # noqa: E402
    TrialSpec,
    closed_loop,
    run_task,
    trial_specs,
    worker_context,
)

GOAL = np.array([[-0.15, -0.17, 0.004], [0.1, -0.17, 0.004], [0.1, -0.09, 0.004]])


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("study-cache"))


def small(cache, **changes) -> StudyOptions:
    base = {
        "trials": 2,
        "policies": ("modified",),
        "max_actions": 3,
        "cache_dir": cache,
    }
    return StudyOptions(**{**base, **changes})


def _easy(context):
    sim = context.simulator
    sim.reset(GOAL)
    goal_points = sim.cable_points()
    goal = encode(goal_points, context.graph)
    tail = goal_points[-1]
    sim.pick_and_place(tail, tail + np.array([-0.04, 0.0, 0.0]))
    return goal_points, goal, sim.cable_points()


def test_closed_loop_matches_an_easy_case(cache):
    options = small(cache, max_actions=6)
    context = worker_context(options)
    goal_points, goal, start = _easy(context)
    record = closed_loop(
        context,
        options,
        TrialSpec(0, (0, 0), "random", "random"),
        ("modified", "paper"),
        start,
        goal,
        start_distance=0,
        setup_time_s=0.0,
        attempts=1,
        goal_points=goal_points,
    )
    assert record.outcome == "matched", record.reason
    assert 1 <= record.actions <= 6
    assert record.iterations[-1].distance == 0
    assert record.iterations[0].route_time_s is not None


def test_an_encoding_failure_is_a_recorded_failure(cache, monkeypatch):
    options = small(cache)
    context = worker_context(options)
    goal_points, goal, start = _easy(context)
    calls = {"n": 0}
    real = loop_module.encode

    def flaky(points, graph, **kw):
        calls["n"] += 1
        if calls["n"] > 1:
            raise EncodingError("the cable passes through fixture 'post_1' (test)")
        return real(points, graph, **kw)

    monkeypatch.setattr(loop_module, "encode", flaky)
    record = closed_loop(
        context,
        options,
        TrialSpec(0, (0, 0), "random", "random"),
        ("modified", "paper"),
        start,
        goal,
        start_distance=0,
        setup_time_s=0.0,
        attempts=1,
        goal_points=goal_points,
    )
    assert record.outcome == "failed"
    assert record.reason.startswith("encoding: the cable passes through fixture 'post_1'")
    assert record.actions == 1


def test_a_crashing_trial_becomes_a_failure_record(cache, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("policy exploded")

    monkeypatch.setattr(loop_module, "decide", boom)
    records = run_task(small(cache), TrialSpec(0, (0, 0), "random", "random"), [("plain", "unit")])
    assert len(records) == 1
    assert records[0]["outcome"] == "failed"
    assert "RuntimeError: policy exploded" in records[0]["reason"]


def test_trials_are_deterministic(cache):
    options = small(cache, policies=("modified", "naive"))
    spec = TrialSpec(1, (0, 1), "random", "random")
    a = run_task(options, spec, options.variants)
    b = run_task(options, spec, options.variants)
    keys = ("start", "goal", "outcome", "actions", "length_m", "seed", "start_distance")
    assert [{k: r[k] for k in keys} for r in a] == [{k: r[k] for k in keys} for r in b]
    assert a[0]["start"] and a[0]["goal"]
    assert [it["configuration"] for it in a[0]["iterations"]] == [
        it["configuration"] for it in b[0]["iterations"]
    ]


def test_records_are_appended_and_resume_skips_finished_trials(cache, tmp_path):
    out = tmp_path / "study"
    run_study(small(cache), out, workers=1, plots=False)
    lines = (out / TRIALS_FILE).read_text().splitlines()
    assert len(lines) == 2 and all(json.loads(line)["trial"] in (0, 1) for line in lines)
    with pytest.raises(StudyError, match="--resume"):
        run_study(small(cache), out, workers=1, plots=False)
    with pytest.raises(StudyError, match="other options"):
        run_study(small(cache, seed=5), out, workers=1, resume=True, plots=False)
    # an interrupted write leaves a partial line: it is skipped, the finished trials are kept
    with (out / TRIALS_FILE).open("a") as f:
        f.write('{"trial": 2, "varia')
    summary = run_study(small(cache, trials=3), out, workers=1, resume=True, plots=False)
    records = read_records(out / TRIALS_FILE)
    assert sorted(r.trial for r in records) == [0, 1, 2]
    assert (out / TRIALS_FILE).read_text().splitlines()[:2] == lines  # untouched, not rerun
    assert summary["variants"]["modified/paper"]["trials"] == 3


def test_dask_local_cluster_gives_the_local_records(cache, tmp_path):
    distributed = pytest.importorskip("distributed")
    options = small(cache, trials=2, max_actions=2)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        run_study(options, tmp_path / "dask", dask_client=client, plots=False)
    run_study(options, tmp_path / "local", workers=1, plots=False)
    key = ("trial", "variant", "outcome", "actions", "start", "goal")

    def rows(folder):
        return sorted(
            tuple(getattr(r, k) for k in key if k) for r in read_records(folder / TRIALS_FILE)
        )

    assert rows(tmp_path / "dask") == rows(tmp_path / "local")


def test_cli_runs_a_small_study_end_to_end(cache, tmp_path, capsys):
    out = tmp_path / "cli"
    code = main(
        [
            "study",
            "nist_board",
            "--trials",
            "2",
            "--seed",
            "3",
            "--policy",
            "modified",
            "plain",
            "naive",
            "--max-actions",
            "3",
            "--workers",
            "1",
            "--out",
            str(out),
            "--cache-dir",
            cache,
            "--quiet",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "modified/paper" in printed and "naive" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["variants"]) == {"modified/paper", "plain", "naive"}
    assert summary["machine"]["cores"] >= 1
    assert summary["command"]
    for plot in summary["plots"].values():
        assert (out / plot).stat().st_size > 1000
    assert len(read_records(out / TRIALS_FILE)) == 6
    # the Markdown report has the paper's row and one row per variant in both tables
    assert report_main([str(out)]) == 0
    text = capsys.readouterr().out
    assert text.count("| modified/paper |") == 3 and "| paper (Section V) | 200 |" in text
    # progress table: one row per variant, decisions = iterations that were followed by another
    records = read_records(out / TRIALS_FILE)
    for variant in ("modified/paper", "plain", "naive"):
        decisions = sum(len(r.iterations) - 1 for r in records if r.variant == variant)
        row = next(line for line in text.splitlines() if line.startswith(f"| {variant} | "))
        if decisions:
            assert f"| {variant} | {decisions} |" in text.split("distance lowered")[1]
        assert row
    assert report_main([str(tmp_path / "missing")]) == 1
    assert "cannot report" in capsys.readouterr().err


def test_report_of_a_summary_matches_its_numbers():
    row = {
        "trials": 4,
        "matched": 3,
        "success_rate": 0.75,
        "mean_actions_matched": 5.0,
        "max_actions_matched": 7,
        "mean_actions_all": 6.25,
        "mean_start_distance": 4.0,
        "mean_actions_per_start_distance": 1.25,
        "route_time_median_s": 0.0002,
        "route_time_p99_s": 0.0004,
        "plan_time_median_s": 0.001,
        "plan_time_p99_s": 0.002,
        "gave_up": 1,
        "failed": 0,
        "failure_reasons": {},
        "tunnel_steps": 2,
        "failed_at_tunnel": 1,
        "by_goal_kind": {"random": {"trials": 3, "matched": 2}},
    }
    text = summary_markdown({"variants": {"plain": row}, "command": "polyroute study x"})
    assert "| plain | 4 | 3 | 75.0% | 5.00 | 7 | 6.25 | 4.00 | 1.25 | 0.200 | 0.400 |" in text
    assert "| plain | 1 | 0 | - | 2 | 1 | 2 of 3 | - | - |" in text  # no hold counts: "-"
    held = {**row, "held_steps": 3, "hold_points": 5}
    text = summary_markdown({"variants": {"plain": held}, "arms": 3, "engine": "kinematic"})
    assert "| plain | 1 | 0 | - | 2 | 1 | 2 of 3 | - | 3 (5) |" in text
    assert text.rstrip().endswith("kinematic engine, 3 arms.")
    with pytest.raises(StudyError, match="variants"):
        summary_markdown({})


def test_hand_made_goals_are_spread_over_the_trials():
    specs = trial_specs(StudyOptions(trials=200), ["a", "b", "c", "d", "e"])
    hand = [s for s in specs if s.goal_kind == "hand-made"]
    assert len(hand) == 30
    assert {s.goal_name for s in hand} == {"a", "b", "c", "d", "e"}
    assert [s.seed for s in specs[:2]] == [(0, 0), (0, 1)]


def test_plain_levenshtein_agrees_with_the_unit_cost_router_without_outside():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = tuple(int(v) for v in rng.integers(0, 6, rng.integers(1, 9)))
        b = tuple(int(v) for v in rng.integers(0, 6, rng.integers(1, 9)))
        plain = plain_levenshtein_plan(a, b)
        assert plain.cost == plan_route(a, b, reduce_slack=False).cost
        assert sum(x.cost for x in plain.actions) == plain.cost
        replay = [x.vertex_to for x in plain.actions if x.op != "remove"]
        assert tuple(replay) == plain.goal


def test_unknown_policy_is_a_clear_error():
    from polyroute.studies import PolicyError

    with pytest.raises(PolicyError, match="valid policies"):
        StudyOptions(policies=("greedy",))


def test_a_study_with_the_ur3_in_the_loop_knows_its_arm(cache_dir):
    from polyroute.robot.model import UR3_KEEP_OUT_M

    # the arm plans every step and its base's disk is kept free of grasps, places and paths
    options = StudyOptions(
        scene="nist_board", trials=0, engine="kinematic", robot="ur3", cache_dir=str(cache_dir)
    )
    context = loop_module.worker_context(options)
    assert context.follower is not None and context.keep_out is not None
    assert context.keep_out.radius_m == pytest.approx(UR3_KEEP_OUT_M)
    np.testing.assert_allclose(context.follower.robot.T_world_base, context.scene.T_world_base)
    plain = loop_module.worker_context(StudyOptions(engine="kinematic", cache_dir=str(cache_dir)))
    assert plain.follower is None and plain.keep_out is None
    with pytest.raises(StudyError, match="unknown robot 'ur5'"):
        StudyOptions(robot="ur5")


@pytest.mark.slow  # about 10 s: the UR3 plans and times the steps
def test_a_trial_with_the_ur3_records_how_long_the_arm_takes(cache):
    # the arm's steps are timed joint trajectories: each executed step has its duration, and
    # the trial's robot time is their sum (far side of the board, out of the base's disk)
    options = small(cache, max_actions=6, robot="ur3", engine="kinematic")
    context = worker_context(options)
    sim = context.simulator
    sim.reset(np.array([[-0.15, 0.165, 0.004], [0.06, 0.165, 0.004], [0.06, 0.095, 0.004]]))
    goal_points = sim.cable_points()
    goal = encode(goal_points, context.graph)
    tail = goal_points[-1]
    sim.pick_and_place(tail, tail + np.array([0.09, 0.0, 0.0]))  # round post_3's south side
    assert encode(sim.cable_points(), context.graph).vertices != goal.vertices
    record = closed_loop(
        context, options, TrialSpec(0, (0, 0), "random", "random"), ("modified", "paper"),
        sim.cable_points(), goal, start_distance=0, setup_time_s=0.0, attempts=1,
        goal_points=goal_points,
    )  # fmt: skip
    assert record.outcome == "matched", (record.reason, record.robot_refusals)
    steps = [s for it in record.iterations for s in it.steps]
    assert steps and all(s["duration_s"] > 0.5 for s in steps)  # a UR3 step takes seconds
    assert record.robot_time_s == pytest.approx(sum(s["duration_s"] for s in steps), abs=1e-3)
    again = TrialRecord.from_json(record.to_json())
    assert again.robot_time_s == record.robot_time_s
