"""Screenshots of a static HTML scene with headless Chromium (tests, documentation images)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from polyroute.viz.errors import BrowserNotFoundError, ViewerError

#: Where Debian's chromium package installs the browser.
DEFAULT_CHROMIUM = "/usr/bin/chromium"


@dataclass(frozen=True)
class Screenshot:
    """A screenshot that was taken.

    Attributes:
        path: the PNG file.
        attempts: how many runs it took (a run that times out is retried once).
        time_s: wall-clock time of the successful run [s].
    """

    path: Path
    attempts: int
    time_s: float


def chromium_command(
    html: Path, png: Path, profile: Path, *, chromium: str, width: int, height: int, budget_ms: int
) -> list[str]:
    """The headless Chromium command line (software WebGL, no network, throwaway profile)."""
    return [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        f"--window-size={width},{height}",
        f"--virtual-time-budget={budget_ms}",
        html.resolve().as_uri(),
    ]


def screenshot(
    html: str | os.PathLike[str],
    png: str | os.PathLike[str],
    *,
    chromium: str = DEFAULT_CHROMIUM,
    width: int = 1200,
    height: int = 900,
    budget_ms: int = 5000,
    timeout_s: float = 90.0,
    retry_timeout_s: float = 240.0,
) -> Screenshot:
    """Render ``html`` in headless Chromium and write a PNG to ``png``.

    A run that exceeds ``timeout_s`` (Chromium can stall when the CPU is saturated) is retried
    once with ``retry_timeout_s``.

    Raises:
        BrowserNotFoundError: ``chromium`` is not installed.
        ViewerError: Chromium failed, timed out twice, or wrote no PNG.
    """
    exe = shutil.which(chromium)
    if exe is None:
        raise BrowserNotFoundError(
            f"headless Chromium not found at {chromium!r}; install it (Debian: "
            f"`apt-get install chromium`) or pass chromium= the browser's path"
        )
    html_path, png_path = Path(html), Path(png)
    if not html_path.is_file():
        raise ViewerError(f"no HTML file at {str(html_path)!r} to take a screenshot of")
    failures: list[str] = []
    for attempt, timeout in enumerate((timeout_s, retry_timeout_s), start=1):
        png_path.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory(prefix="polyroute-chromium-") as profile:
            command = chromium_command(
                html_path,
                png_path,
                Path(profile),
                chromium=exe,
                width=width,
                height=height,
                budget_ms=budget_ms,
            )
            start = time.perf_counter()
            try:
                result = subprocess.run(
                    command, capture_output=True, timeout=timeout, check=False, text=True
                )
            except subprocess.TimeoutExpired:
                failures.append(f"attempt {attempt} timed out after {timeout:.0f} s")
                continue
            elapsed = time.perf_counter() - start
        if result.returncode == 0 and png_path.is_file() and png_path.stat().st_size > 0:
            return Screenshot(png_path, attempt, elapsed)
        tail = (result.stderr or "").strip().splitlines()[-3:]
        failures.append(f"attempt {attempt} exited {result.returncode}: {' | '.join(tail)}")
    raise ViewerError(f"Chromium could not screenshot {str(html_path)!r}: {'; '.join(failures)}")
