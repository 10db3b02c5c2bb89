"""Configurations typed by a user: tokens parsed with clear errors, walks checked on the graph."""

from __future__ import annotations

import networkx as nx
import pytest

from polyroute.errors import EncodingError, RoutingError
from polyroute.sequences import check_walk, configuration_from_string, first_break


class Path4:
    """-1 - 0 - 1 - 2 - -1: a graph of three cells in a row."""

    n_cells = 3

    def __init__(self) -> None:
        self.graph = nx.Graph([(-1, 0), (0, 1), (1, 2), (2, -1)])

    def has_vertex(self, vertex: int) -> bool:
        return -1 <= vertex < self.n_cells

    def has_edge(self, u: int, v: int) -> bool:
        return self.graph.has_edge(u, v)


@pytest.mark.parametrize(
    ("text", "expected"),
    [("-1 0 1 -1", (-1, 0, 1, -1)), ("-1,0,1", (-1, 0, 1)), ("  2  ", (2,)), ("1.0 2", (1, 2))],
)
def test_configurations_parse(text, expected):
    assert configuration_from_string(text) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("-1 abc -1", "token 2 ('abc') is not a vertex"),
        ("-1 -2", "token 2 ('-2') is not a vertex"),
        ("1.5", "token 1 ('1.5') is not a vertex"),
        ("nan inf", "token 1 ('nan')"),
        ("", "is empty"),
        (" , ", "is empty"),
        (["--"], "expected vertices such as"),  # argparse hands a list for --current=--
    ],
)
def test_bad_tokens_are_encoding_errors_naming_the_token(text, message):
    with pytest.raises(EncodingError) as info:
        configuration_from_string(text, name="--goal")
    assert message in str(info.value) and str(info.value).startswith("--goal")


def test_walks_pass_and_the_first_break_is_named():
    g = Path4()
    assert check_walk([-1, 0, 1, 2, -1], g) == (-1, 0, 1, 2, -1)
    assert first_break((0, 1, 0), g) is None
    with pytest.raises(RoutingError, match=r"0 and 2 \(positions 2 and 3\) are not adjacent"):
        check_walk([-1, 0, 2, 1, 0], g, name="goal")
    with pytest.raises(RoutingError, match=r"vertex 7 \(position 3\) is not in the graph"):
        check_walk([-1, 0, 7], g)
    with pytest.raises(RoutingError, match="valid: -1 and 0..2"):
        check_walk([5], g)
    with pytest.raises(RoutingError, match="vertex 1 repeats at positions 2 and 3"):
        check_walk([0, 1, 1, 2], g)
