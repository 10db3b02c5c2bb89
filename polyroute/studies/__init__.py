"""Closed-loop routing studies: trials, policies, records, plots, local or Dask execution.

``run_study(StudyOptions(...), out_dir)`` runs the trials and writes ``trials.jsonl`` (one
record per trial and variant), ``summary.json`` and PNG plots. See ``docs/studies.md``.
"""

from __future__ import annotations

from polyroute.studies.policies import POLICIES, TUNNEL_COSTS, PolicyError
from polyroute.studies.records import StudyError, TrialRecord, read_records, summarize
from polyroute.studies.runner import StudyOptions, TrialSpec, run_study, trial_specs

__all__ = [
    "POLICIES",
    "TUNNEL_COSTS",
    "PolicyError",
    "StudyError",
    "StudyOptions",
    "TrialRecord",
    "TrialSpec",
    "read_records",
    "run_study",
    "summarize",
    "trial_specs",
]
