"""``polyroute decompose``'s summary says why the cells' volumes differ from the free volume."""

from __future__ import annotations

import re

from polyroute.cli.decompose import _volume_line
from polyroute.decomposition import Decomposition


def _line(free_m3: float, cells_m3: float, **report: object) -> str:
    return _volume_line(Decomposition((), (), "test", free_m3, dict(report)), cells_m3)


def test_a_gap_is_split_into_what_the_report_accounts_for():
    line = _line(1e-3, 1e-3 - 3.2e-7, dropped_thin_gaps_m3=2e-7, prism_approximation_m3=1e-7)
    assert "0.320 cm^3 less" in line
    assert "0.200 cm^3 in gaps too thin for a cable" in line
    assert "0.100 cm^3 as prisms" in line
    rest = re.search(r"([0-9.]+) mm\^3 less from rounding", line)
    assert rest and abs(float(rest.group(1)) - 20.0) < 1e-6


def test_equal_sums_and_held_fixture_material_are_said_so():
    assert "(equal within 1e-6)" in _line(1e-3, 1e-3 * (1 + 1e-8))
    held = _line(1e-3, 1.2e-3, cells_hold_fixtures=True)
    assert "hold 200.000 cm^3 of fixture material" in held


def test_the_command_prints_the_thinnest_cell(capsys):
    from polyroute.cli import main

    assert main(["decompose", "nist_board"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"thinnest [0-9.]+ mm across \(cell \d+\)", out)
    assert "fixture material around their corners" in out
