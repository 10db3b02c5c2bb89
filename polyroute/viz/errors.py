"""Errors of the viewer package."""

from __future__ import annotations

from polyroute.errors import PolyrouteError


class ViewerError(PolyrouteError):
    """The viewer cannot be started, reached or written (port in use, no server, bad path)."""


class BrowserNotFoundError(ViewerError):
    """The headless browser used for screenshots is not installed."""
