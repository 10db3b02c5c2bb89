"""Crash safety of studies: workers die with a killed driver; torn files do not stop --resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from polyroute.studies import StudyOptions, read_records, run_study
from polyroute.studies.records import STUDY_FILE, SUMMARY_FILE, TRIALS_FILE, StudyError
from polyroute.studies.report import main as report_main


def small(cache_dir, **changes) -> StudyOptions:
    base = {
        "trials": 2,
        "policies": ("modified",),
        "max_actions": 3,
        "engine": "kinematic",
        "cache_dir": str(cache_dir),
    }
    return StudyOptions(**{**base, **changes})


@pytest.mark.skipif(sys.platform == "win32", reason="kill -9 is POSIX")
def test_workers_die_with_a_killed_driver(tmp_path, cache_dir):
    command = [sys.executable, "-m", "polyroute", "study", "nist_board", "--engine", "kinematic"]
    command += ["--trials", "5000", "--workers", "2", "--policy", "modified", "--no-plots"]
    command += ["--quiet", "--cache-dir", str(cache_dir), "--out", str(tmp_path / "s")]
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90
        children: list[psutil.Process] = []
        while time.monotonic() < deadline and driver.poll() is None:
            children = psutil.Process(driver.pid).children(recursive=True)
            trials = tmp_path / "s" / TRIALS_FILE
            if len(children) >= 2 and trials.is_file() and trials.stat().st_size > 0:
                break  # the workers are running trials
            time.sleep(0.2)
        assert driver.poll() is None, driver.stderr.read().decode()
        assert len(children) >= 2, "the workers never started"
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(timeout=10)
        _, alive = psutil.wait_procs(children, timeout=5)
        assert not alive, f"{len(alive)} of {len(children)} workers outlived their driver"
    finally:  # leave nothing running, whatever failed
        if driver.poll() is None:
            driver.kill()
        for child in children:
            try:
                child.kill()
            except psutil.NoSuchProcess:
                pass
    # what the killed study left is readable: study.json whole, records whole or skipped
    assert json.loads((tmp_path / "s" / STUDY_FILE).read_text())["engine"] == "kinematic"
    assert read_records(tmp_path / "s" / TRIALS_FILE)


@pytest.mark.parametrize("torn", [b"", b'{"scene": "nist_bo'])
def test_resume_survives_a_torn_study_file(tmp_path, cache_dir, caplog, torn):
    out = tmp_path / "s"
    run_study(small(cache_dir), out, workers=1, plots=False)
    (out / STUDY_FILE).write_bytes(torn)
    with open(out / TRIALS_FILE, "ab") as handle:  # and a record cut off mid-write
        handle.write(b'{"trial": 2, "seed": [0, 2], "varia')
    summary = run_study(small(cache_dir, trials=3), out, workers=1, resume=True, plots=False)
    assert "kept the 2 complete records" in caplog.text
    assert summary["variants"]["modified/paper"]["trials"] == 3
    assert json.loads((out / STUDY_FILE).read_text())["trials"] == 3
    assert sorted(r.trial for r in read_records(out / TRIALS_FILE)) == [0, 1, 2]


def test_resume_with_a_torn_study_file_refuses_another_seed(tmp_path, cache_dir):
    out = tmp_path / "s"
    run_study(small(cache_dir, trials=1), out, workers=1, plots=False)
    (out / STUDY_FILE).write_bytes(b"{")
    with pytest.raises(StudyError, match="seed 0, not --seed 4"):
        run_study(small(cache_dir, trials=1, seed=4), out, workers=1, resume=True, plots=False)


def test_report_of_a_torn_summary_says_what_to_do(tmp_path, cache_dir, capsys):
    out = tmp_path / "s"
    run_study(small(cache_dir, trials=1), out, workers=1, plots=False)
    text = (out / SUMMARY_FILE).read_text()
    (out / SUMMARY_FILE).write_text(text[: len(text) // 2])
    assert report_main([str(out)]) == 1
    assert "--resume" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        report_main(["--help"])
    assert info.value.code == 0
    assert "STUDY_DIR" in capsys.readouterr().out
