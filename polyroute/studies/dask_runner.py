"""Run study tasks on a Dask cluster (dask.distributed), streaming records back as they end.

The scheduler ships :func:`polyroute.studies.runner.run_task` with its arguments to the workers;
each worker thread builds its scene, graph and simulator once and keeps them for later tasks.
The workers need polyroute and its ``sim`` extra installed, and the scene reachable by name or
path on every worker.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

from polyroute.errors import BackendMissingError
from polyroute.studies.loop import run_task
from polyroute.studies.options import StudyOptions, TrialSpec
from polyroute.studies.records import StudyError


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise BackendMissingError(
            "running a study on a Dask cluster needs dask.distributed; install it with "
            "`pip install 'dask[distributed]'` (or polyroute's `sim` extra)"
        ) from exc
    return distributed


def run_on_dask(
    options: StudyOptions,
    tasks: Sequence[tuple[TrialSpec, tuple[tuple[str, str], ...]]],
    *,
    address: str | None = None,
    client: Any = None,
) -> Iterator[list[dict[str, Any]]]:
    """Submit every task to the cluster at ``address`` (or ``client``); yield results as ready.

    Raises:
        StudyError: neither an address nor a client, or the scheduler cannot be reached.
        BackendMissingError: dask.distributed is not installed.
    """
    distributed = _distributed()
    own = client is None
    if own:
        if not address:
            raise StudyError("give a Dask scheduler address (e.g. tcp://10.0.0.5:8786) or client")
        try:
            client = distributed.Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise StudyError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from exc
    try:
        futures = [
            client.submit(run_task, options, spec, variants, pure=False) for spec, variants in tasks
        ]
        for future in distributed.as_completed(futures):
            yield future.result()
    finally:
        if own:
            client.close()
