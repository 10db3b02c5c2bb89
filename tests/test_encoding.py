from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from polyroute.cables import cable_through_walk, random_walk
from polyroute.encoding import EncodeOptions, encode, read_cable, resample
from polyroute.errors import EncodingError
from polyroute.graph import build_graph
from polyroute.locate import locator_for
from polyroute.sequences import reduce_slack

from conftest import rigid_transforms

SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
R = 0.003  # cable centre height on the board [m]


def _walk(graph, seed: int, steps: int) -> list[int]:
    rng = np.random.default_rng(seed)
    return random_walk(graph, steps=steps, rng=rng, start=int(rng.integers(-1, len(graph.cells))))


@SETTINGS
@given(seed=st.integers(0, 10_000), steps=st.integers(0, 30))
def test_cable_through_a_walk_encodes_as_that_walk(nist, seed, steps):
    walk = _walk(nist.graph, seed, steps)
    config = encode(cable_through_walk(nist.graph, walk), nist.graph)
    assert config.vertices == reduce_slack(walk, nist.graph.junctions)
    assert nist.graph.is_walk(config.vertices)
    assert nist.graph.is_walk(config.unreduced)


@SETTINGS
@given(seed=st.integers(0, 10_000), steps=st.integers(1, 20))
def test_wiggling_inside_cells_keeps_the_configuration(nist, seed, steps):
    g = nist.graph
    walk = _walk(g, seed, steps)
    base = cable_through_walk(g, walk)
    config = encode(base, g)
    rng = np.random.default_rng(seed)
    wiggled = [base[0]]
    for p, q in zip(base[:-1], base[1:], strict=True):
        # detour via random points of the cell holding the segment's midpoint (convex: the
        # detour stays inside it, so no fixture is crossed)
        # (cells of the corners backend hold fixture wedges at their corners: the detour
        # keeps clear of the fixtures too)
        mid = 0.5 * (p + q)
        v = int(locator_for(g).locate(mid[None])[0])
        if v >= 0:
            cell = g.cells[v]
            for _ in range(int(rng.integers(0, 3))):
                w = rng.dirichlet(np.ones(len(cell.vertices_m)))
                inner = 0.98 * (w @ cell.vertices_m) + 0.02 * cell.centroid_m
                if _clear(g, wiggled[-1], inner) and _clear(g, inner, q):
                    wiggled.append(inner)
        wiggled.append(q)
    assert encode(np.array(wiggled), g).vertices == config.vertices


def _clear(g, p: np.ndarray, q: np.ndarray) -> bool:
    """The segment p-q keeps out of every fixture piece (checked at 1 mm steps)."""
    steps = max(int(np.linalg.norm(q - p) / 1e-3), 2)
    points = p + (q - p) * np.linspace(0.0, 1.0, steps)[:, None]
    return all((piece.signed_distance_bound(points) > 1e-4).all() for _, piece in g.fixture_pieces)


def test_slack_is_reduced_but_kept(nist):
    g = nist.graph
    a = 0
    b = g.neighbors(a)[0]
    config = encode(cable_through_walk(g, [a, b, a]), g)
    assert config.vertices == (a,)
    assert config.unreduced == (a, b, a)
    kept = encode(cable_through_walk(g, [a, b, a]), g, options=EncodeOptions(reduce_slack=False))
    assert kept.vertices == (a, b, a)
    # spans cover all samples in order
    assert config.spans[0] == (0, len(config.samples_m))


def test_two_sides_of_a_post_differ(nist):
    post = np.array([-0.13, 0.0])  # post_4
    left = np.array([[-0.13, -0.10, R], [-0.15, 0.0, R], [-0.13, 0.10, R]])
    right = np.array([[-0.13, -0.10, R], [-0.11, 0.0, R], [-0.13, 0.10, R]])
    assert np.linalg.norm(left[1, :2] - post) > 0.01
    a, b = encode(left, nist.graph), encode(right, nist.graph)
    assert a.vertices[0] == b.vertices[0] and a.vertices[-1] == b.vertices[-1]
    assert a.vertices != b.vertices


def test_bridge_passage_is_a_tunnel_vertex(nist):
    under = np.array([[-0.07, -0.12, R], [-0.07, 0.0, R]])  # under bridge_1's deck
    config = encode(under, nist.graph)
    assert any(nist.graph.is_tunnel(v) for v in config.vertices)
    beside = np.array([[-0.13, -0.07, R], [-0.13, -0.03, R]])
    assert not any(nist.graph.is_tunnel(v) for v in encode(beside, nist.graph).vertices)


@pytest.mark.parametrize("T", rigid_transforms())
def test_encoding_is_invariant_under_rigid_motion(nist, cache_dir, T):
    from polyroute.decomposition import decompose
    from polyroute.transforms import transform_points

    moved = nist.scene.moved(T)
    g = build_graph(decompose(moved, cache_dir=cache_dir), moved)
    cable = read_cable(nist.scene.folder / "cables" / "current.csv")
    assert encode(transform_points(T, cable), g).vertices == encode(cable, nist.graph).vertices


def test_outside_and_lifted_samples(nist):
    g = nist.graph
    locator = locator_for(g)
    lifted = locator.locate(np.array([[0.15, 0.15, 0.5], [0.15, 0.15, 0.003]]))
    assert lifted[0] == lifted[1] >= 0  # above the work volume counts as the cell beneath
    assert locator.locate(np.array([[0.3, 0.0, 0.003], [0.0, -0.25, 0.0]])).tolist() == [-1, -1]
    config = encode(np.array([[-0.3, 0.15, R], [0.3, 0.15, R]]), g)
    assert config.vertices[0] == config.vertices[-1] == -1


def test_grid_and_fcl_locators_agree(nist):
    rng = np.random.default_rng(3)
    lo, hi = nist.scene.work_bounds_board
    points = rng.uniform(lo - [0.02, 0.02, 0], hi + [0.02, 0.02, 0.02], size=(3000, 3))
    # keep points that are not inside a fixture
    depth = np.array([-p.signed_distance_bound(points) for _, p in nist.graph.fixture_pieces])
    points = points[depth.max(axis=0) < 0]
    grid = locator_for(nist.graph, "grid").locate(points)
    fcl = locator_for(nist.graph, "fcl").locate(points)
    assert np.array_equal(grid, fcl)
    brute = np.array(
        [
            -1
            if not (lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1])
            else int(
                np.argmin(
                    [
                        c.signed_distance_bound(np.minimum(p, [9, 9, hi[2] - 1e-9])[None])[0]
                        for c in nist.graph.cells
                    ]
                )
            )
            for p in points
        ]
    )
    assert np.array_equal(grid, brute)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        ([[0, 0, 0]], "at least 2"),
        ([[0, 0], [1, 1]], r"shape \(N, 3\)"),
        ([[0, 0, 0], [np.nan, 0, 0]], "not finite"),
        ([[0, 0, 0], [0, 0, 0]], "zero length"),
        ("abc", "must"),
    ],
)
def test_malformed_points(nist, points, message):
    with pytest.raises(EncodingError, match=message):
        encode(points, nist.graph)


def test_cable_through_a_fixture_names_it(nist):
    with pytest.raises(EncodingError, match="post_4"):
        encode(np.array([[-0.16, 0.0, R], [-0.10, 0.0, R]]), nist.graph)
    with pytest.raises(EncodingError, match="below the board"):
        encode(np.array([[0.15, 0.15, -0.01], [0.16, 0.15, -0.01]]), nist.graph)
    # perception noise: a sample 1 mm inside a post is tolerated
    noisy = np.array([[-0.15, -0.05, R], [-0.1385, 0.0, R], [-0.15, 0.05, R]])
    encode(noisy, nist.graph)


def test_huge_input_is_refused_quickly(nist):
    with pytest.raises(EncodingError, match="limit"):
        encode(np.zeros((2_000_001, 3)), nist.graph)
    with pytest.raises(EncodingError, match="spacing"):
        encode(np.array([[0, 0, R], [1e4, 0, R]]), nist.graph)


def test_read_cable_formats(tmp_path, nist):
    pts = np.array([[-0.3, 0.15, R], [0.0, 0.16, R], [0.3, 0.15, R]])
    np.save(tmp_path / "c.npy", pts)
    (tmp_path / "c.json").write_text(json.dumps({"points": pts.tolist()}))
    (tmp_path / "c.csv").write_text(
        "# comment\nx,y,z\n" + "\n".join(",".join(map(str, p)) for p in pts)
    )
    for name in ("c.npy", "c.json", "c.csv"):
        assert np.allclose(read_cable(tmp_path / name), pts)
    (tmp_path / "bad.csv").write_text("1,2\n3,4\n")
    with pytest.raises(EncodingError):
        read_cable(tmp_path / "bad.csv")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(EncodingError):
        read_cable(tmp_path / "bad.json")
    (tmp_path / "x.txt").write_text("1,2,3\n4,5,6\n")
    with pytest.raises(EncodingError, match="unknown type"):
        read_cable(tmp_path / "x.txt")
    with pytest.raises(EncodingError, match="does not exist"):
        read_cable(tmp_path / "missing.csv")


def test_resample_is_even():
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0]], dtype=float)
    samples, arc = resample(pts, 0.01)
    steps = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    assert np.allclose(np.diff(arc), arc[1] - arc[0])
    assert np.all(steps <= 0.01 + 1e-12)
    assert np.allclose(samples[[0, -1]], pts[[0, -1]])


def _same_encoding(a, b) -> None:
    assert a.vertices == b.vertices and a.unreduced == b.unreduced and a.spans == b.spans
    assert np.array_equal(a.sample_vertices, b.sample_vertices)
    assert np.array_equal(a.samples_m, b.samples_m)
    assert np.array_equal(a.arc_length_m, b.arc_length_m)


STEP_BY_STEP = EncodeOptions(fast_path=False)


def _same_as_step_by_step(points, g) -> None:
    """The default (compiled) encoding equals the step-by-step one, errors included."""
    try:
        reference = encode(points, g, options=STEP_BY_STEP)
    except EncodingError as exc:
        with pytest.raises(EncodingError) as fast:
            encode(points, g)
        assert str(fast.value) == str(exc)
        return
    _same_encoding(encode(points, g), reference)


@pytest.mark.parametrize("name", ["nist_board", "two_level"])
@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(seed=st.integers(0, 10_000), steps=st.integers(0, 25), noise_mm=st.floats(0, 3))
def test_compiled_walk_equals_the_step_by_step_encoder(corpus, name, seed, steps, noise_mm):
    # the fused kernel against resample + locate + refinement rounds in numpy, on cables through
    # random walks with lateral noise, on both scenes and both backends
    g = corpus[name].graph
    rng = np.random.default_rng(seed)
    base = cable_through_walk(g, _walk(g, seed, steps))
    base, _ = resample(base, 0.004)
    noisy = base + rng.normal(0, noise_mm / 1000, base.shape) * [1, 1, 0]
    for points in (base, noisy):
        _same_as_step_by_step(points, g)


def test_compiled_walk_handles_the_bundled_cables(nist):
    # the fast path is taken (not always handed back) for ordinary cables, and is what the
    # default options use
    from polyroute.compiled_walk import compiled_walk

    g = nist.graph
    for cable in ("current.csv", "goal.csv"):
        points = read_cable(nist.scene.folder / "cables" / cable)
        assert compiled_walk(points, g, locator_for(g), EncodeOptions()) is not None
        _same_encoding(encode(points, g), encode(points, g, options=STEP_BY_STEP))


def test_step_by_step_path_still_resolves_what_the_kernel_hands_back(nist_layered):
    # an end 1 mm inside a post is in no exact cell: the kernel hands the cable back, the
    # step-by-step encoder resolves it within the perception tolerance
    from polyroute.compiled_walk import compiled_walk

    noisy = np.array([[-0.15, -0.05, R], [-0.136, 0.0, R]])  # post_4: radius 7 mm at x = -0.13
    g = nist_layered.graph
    assert compiled_walk(noisy, g, locator_for(g), EncodeOptions()) is None
    _same_encoding(encode(noisy, g), encode(noisy, g, options=STEP_BY_STEP))


@pytest.mark.parametrize("method", ["grid", "fcl"])
def test_a_wider_perception_tolerance_resolves_samples_inside_a_fixture(nist, method):
    # a tolerance wider than the grid's table was built for: the nearest cell comes from the
    # cells' bounding boxes (this recursed without end in the grid locator)
    import dataclasses

    from polyroute.tolerances import TOL

    tol = dataclasses.replace(TOL, penetration_m=0.0025)
    inside = np.array([[-0.15, -0.05, R], [-0.136, 0.0, R]])  # post_4: radius 7 mm at x = -0.13
    wide = encode(inside, nist.graph, options=EncodeOptions(tol=tol, method=method))
    assert wide.vertices == encode(inside, nist.graph).vertices
    deeper = np.array([[-0.15, -0.05, R], [-0.13, 0.0, R]])  # 3 mm inside (above its bottom)
    with pytest.raises(EncodingError, match="post_4"):
        encode(deeper, nist.graph, options=EncodeOptions(tol=tol, method=method))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", [0, 3, 9])
def test_non_finite_arrays_taking_the_compiled_walk_are_refused(nist, bad, where):
    # a float64 (N, 3) array skips the up-front validation; the walk's length check catches it
    points = np.column_stack([np.linspace(-0.1, 0.1, 10), np.zeros(10), np.full(10, R)])
    points[where, where % 3] = bad
    with pytest.raises(EncodingError, match=rf"point {where} is not finite"):
        encode(points, nist.graph)


def test_plain_arrays_skip_validation_whatever_their_dtype_object(nist, monkeypatch):
    # a resampled cable comes out of a compiled kernel with a float64 dtype object of its own;
    # it is as plain as a numpy-made array (no up-front validation), a byte-swapped one is not
    import polyroute.encoding as encoding

    made = np.array(read_cable(nist.scene.folder / "cables" / "current.csv"))
    resampled, _ = resample(made, 0.004)
    swapped = made.astype(">f8")
    calls = []
    original = encoding.validate_points
    monkeypatch.setattr(
        encoding, "validate_points", lambda p, **kw: calls.append(p) or original(p, **kw)
    )
    for points in (made, resampled):
        encode(points, nist.graph)
    assert calls == []
    assert encode(swapped, nist.graph).vertices == encode(made, nist.graph).vertices
    assert len(calls) == 1 and calls[0] is swapped


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(st.lists(st.integers(-1, 4), min_size=1, max_size=60), st.booleans())
def test_walk_summary_matches_the_sequence_functions(walk, reduce):
    from polyroute import halfspace_kernels
    from polyroute.sequences import collapse_repeats, reduce_slack_with_origin

    vertices = np.array(walk, dtype=np.int64)
    c, r, *packed = halfspace_kernels.summarize_walk(vertices, reduce).tolist()
    collapsed, reduced, span_starts = packed[:c], packed[c : c + r], packed[c + r :]
    assert len(span_starts) == r + 1
    expected_collapsed = collapse_repeats(walk)
    assert tuple(collapsed) == expected_collapsed
    run_starts = [k for k in range(len(walk)) if k == 0 or walk[k] != walk[k - 1]]
    if reduce:
        expected, origin = reduce_slack_with_origin(expected_collapsed)
    else:
        expected, origin = expected_collapsed, tuple(range(len(expected_collapsed)))
    assert tuple(reduced) == expected
    assert span_starts == [run_starts[k] for k in origin] + [len(walk)]


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=1, max_size=30))
def test_cached_tangents_equal_the_tangent_function(points):
    from polyroute.encoding import unit_tangent, unit_tangents

    samples = np.array(points, dtype=float).reshape(-1, 3)
    samples = np.vstack([samples, samples[-1:]])  # coincident samples: the degenerate case too
    tangents = unit_tangents(samples)
    for k in range(len(samples)):
        assert np.array_equal(tangents[k], unit_tangent(samples, k))
    with pytest.raises(ValueError):
        tangents[0, 0] = 2.0


def test_configuration_tangents_are_computed_once(nist):
    config = encode(np.array([[-0.05, -0.18, R], [0.05, -0.18, R], [0.08, -0.1, R]]), nist.graph)
    one = config.tangent_at(3)  # computed alone, kept, read-only
    assert one is config.tangent_at(3) and not one.flags.writeable
    assert np.array_equal(one, config.tangents[3])
    assert config.tangent_at(4).base is config.tangents  # once all are known, views of them
    assert np.allclose(np.linalg.norm(config.tangents, axis=1), 1.0)
    with pytest.raises(ValueError):
        one[0] = 2.0


@pytest.mark.parametrize("name", ["nist_board", "two_level"])
@settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    seed=st.integers(0, 10_000),
    wall=st.sampled_from(["cell", "fixture"]),
    slope=st.sampled_from([0.0, 1e-7, 1e-5, 1e-3, 0.05]),
    offset_m=st.sampled_from([-3e-3, -1.5e-3, -1e-6, -1e-7, 0.0, 1e-7, 1e-6, 1e-5, 1e-3]),
    rise_mm=st.floats(0, 2),
)
def test_plane_tests_skipped_by_the_walk_keep_its_result(
    corpus, name, seed, wall, slope, offset_m, rise_mm
):
    # The compiled walk skips the plane tests of samples near the last one tested in the same
    # cell. Cables that graze a cell's or a fixture's side wall, at offsets around the plane
    # tolerance and the perception tolerance (inside the fixture for negative offsets), with
    # tiny approach slopes, rising and falling, probe those bounds: the result must be the
    # step-by-step encoder's, sample by sample, errors included.
    g = corpus[name].graph
    rng = np.random.default_rng(seed)
    up = np.asarray(g.T_world_board, dtype=float)[:3, 2]
    solids = g.cells if wall == "cell" else [piece for _, piece in g.fixture_pieces]
    solid = solids[rng.integers(len(solids))]
    side = [e for e in solid.equations if abs(e[:3] @ up) < 0.9]
    if not side:
        return
    a, b, c, d = side[rng.integers(len(side))]
    normal = np.array([a, b, c])
    centre = solid.vertices_m.mean(axis=0)
    on_wall = centre - (normal @ centre + d) * normal + offset_m * normal
    if wall == "fixture":
        on_wall = on_wall - (on_wall @ up) * up + R * up  # at cable height on the board
    along = np.cross(normal, up)
    along /= np.linalg.norm(along)
    t = np.linspace(-0.03, 0.03, 40)[:, None]
    line = on_wall + t * along + (t * slope) * normal
    line += up * (rise_mm / 1000) * np.sin(np.linspace(0, 3 * np.pi, 40))[:, None]
    _same_as_step_by_step(np.ascontiguousarray(line), g)


# One cell (a box cut by a slanted wall) alone in a one-voxel grid: every point has the single
# candidate, so the walk's skipped plane tests are probed wherever a path leaves the cell.
_BOX_PLANES = np.array(
    [
        [
            [1, 0, 0, -0.5],
            [-1, 0, 0, -0.5],
            [0, 1, 0, -0.5],
            [0, -1, 0, -0.5],
            [0, 0, -1, 0.0],  # the board (flat)
            [0, 0, 1, -0.8],  # the top (flat)
            [0.6, 0.8, 0, -0.45],  # a slanted side wall
        ]
    ],
    dtype=float,
)


def _box_arguments(plane_m: float):
    from polyroute import halfspace_kernels as hk

    eye = np.eye(4)
    volume = (eye, eye.copy(), np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.0]))
    limits = np.array([1e-4, 2e-3, plane_m, 1.0 + 1e-9])
    flat = np.linalg.norm(_BOX_PLANES[:, :, :2], axis=2) <= hk.FLAT_SLOPE
    counts = np.array([7], dtype=np.int64)
    table = np.zeros((1, 1), dtype=np.int32)
    grid_lo, voxel_m, dims = (
        np.array([-1.0, -1.0, 0.0]),
        np.array([2.0, 2.0, 1.0]),
        np.ones(3, np.int64),
    )
    grid = (grid_lo, voxel_m, dims, table, _BOX_PLANES, counts, flat)
    return volume, limits, grid


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(
    start=st.tuples(st.floats(-0.4, 0.3), st.floats(-0.4, 0.3), st.floats(0.0, 0.7)),
    heading=st.floats(0, 2 * np.pi),
    climb=st.floats(-4, 4),
    step_m=st.sampled_from([1e-7, 1e-6, 1e-4, 2e-3, 0.02]),
    plane_m=st.sampled_from([0.0, 1e-6, 1e-3]),
    wobble=st.floats(0, 1),
)
def test_locating_a_path_skips_only_plane_tests_whose_answer_is_known(
    start, heading, climb, step_m, plane_m, wobble
):

    rng = np.random.default_rng(int(heading * 1e6))
    direction = np.array([np.cos(heading), np.sin(heading), climb])
    steps = direction * step_m + rng.normal(0, wobble * step_m, (400, 3))
    path = np.ascontiguousarray(np.array(start) + np.cumsum(steps, axis=0))
    _locate_rows_matches_per_point_location(path, *_box_arguments(plane_m))


def _locate_rows_matches_per_point_location(path, volume, limits, grid):
    from polyroute import halfspace_kernels as hk

    expected = []  # per point, every plane tested: -1 beside the volume, -2 in no cell
    for x, y, z in path:
        code, cx, cy, cz = hk.to_volume(x, y, z, *volume, limits[0], limits[1])
        if code == hk.BESIDE:
            v = -1
        else:
            best, value = hk.grid_best(cx, cy, cz, *grid[:6])
            v = best if code == hk.IN_VOLUME and best >= 0 and value <= limits[2] else -2
        expected.append(v)
        if v == -2:
            break
    out = np.full(len(path), -9, dtype=np.int64)
    located = hk._locate_rows(path, 0, len(path), out, volume, limits, grid)
    assert located == (expected[-1] != -2)
    done = len(expected) if located else len(expected) - 1
    assert out[:done].tolist() == expected[:done]
    assert (out[done:] == -9).all()  # it stopped at the first point in no cell, as it must


# Three overlapping cells, all candidates of a one-voxel grid: cells 0 and 1 share their x
# walls and their -y wall (equal values wherever those planes are the largest: ties), cell 1
# reaches further in +y (it wins there), cell 2 is a slanted box across both.
_OVERLAP_PLANES = np.array(
    [
        [[1, 0, 0, -0.5], [-1, 0, 0, -0.5], [0, 1, 0, -0.5], [0, -1, 0, -0.5], [0, 0, -1, 0]],
        [[1, 0, 0, -0.5], [-1, 0, 0, -0.5], [0, 1, 0, -2.5], [0, -1, 0, -0.5], [0, 0, -1, 0]],
        [
            [0.6, 0.8, 0, -0.3],
            [-0.6, -0.8, 0, -0.3],
            [-0.8, 0.6, 0, -0.4],
            [0.8, -0.6, 0, -0.4],
            [0, 0, -1, 0],
        ],
    ],
    dtype=float,
)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(
    start=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 2.0), st.floats(0.0, 0.5)),
    heading=st.floats(0, 2 * np.pi),
    step_m=st.sampled_from([1e-3, 0.01, 0.05]),
    quantum=st.sampled_from([0.0, 0.125]),
    split=st.booleans(),
)
# from cell 1 (deepest there) across into the voxel that does not list it
@example(start=(-0.3, 1.0, 0.2), heading=0.0, step_m=0.01, quantum=0.0, split=True)
def test_locating_a_path_through_overlapping_candidates_keeps_the_deepest_cell(
    start, heading, step_m, quantum, split
):
    # several candidates per voxel: the previous point's cell is tested first, the others stop
    # early; the result must still be the smallest value among the voxel's candidates, the
    # smaller cell on a tie (points on a 1/8 lattice make exact ties between cells 0 and 1
    # common). With ``split`` the grid has two voxels (x < 0, x >= 0) and cell 1 is left out of
    # the second one's candidates: only a voxel's candidates may be chosen.
    from polyroute import halfspace_kernels as hk

    eye = np.eye(4)
    volume = (eye, eye.copy(), np.array([-1.0, -1.0, 0.0]), np.array([1.0, 3.0, 1.0]))
    limits = np.array([1e-4, 2e-3, 1e-6, 1.0 + 1e-9])
    flat = np.linalg.norm(_OVERLAP_PLANES[:, :, :2], axis=2) <= hk.FLAT_SLOPE
    counts = np.array([5, 5, 5], dtype=np.int64)
    grid_lo = np.array([-1.0, -1.0, 0.0])
    if split:
        table = np.array([[0, 1, 2], [0, 2, -1]], dtype=np.int32)
        voxel_m, dims = np.array([1.0, 4.0, 1.0]), np.array([2, 1, 1], dtype=np.int64)
    else:
        table = np.array([[0, 1, 2]], dtype=np.int32)
        voxel_m, dims = np.array([2.0, 4.0, 1.0]), np.ones(3, np.int64)
    grid = (grid_lo, voxel_m, dims, table, _OVERLAP_PLANES, counts, flat)
    direction = np.array([np.cos(heading), np.sin(heading), 0.0])
    path = np.array(start) + np.outer(np.arange(1, 201), direction * step_m)
    if quantum:
        path = np.round(path / quantum) * quantum
    _locate_rows_matches_per_point_location(np.ascontiguousarray(path), volume, limits, grid)


def test_a_jump_across_a_gap_names_the_gap_and_two_distinct_points(nist_layered):
    # a decomposition with one cell taken out: a cable across the hole jumps between cells
    # that are not adjacent, and the message says why and where, with two different points
    import dataclasses
    import re

    scene, d = nist_layered.scene, nist_layered.decomposition
    largest = int(np.argmax([c.volume_m3 for c in d.cells]))
    hole = d.cells[largest]
    holed = dataclasses.replace(d, cells=d.cells[:largest] + d.cells[largest + 1 :])
    g = build_graph(holed, scene)
    centre = hole.centroid_m
    lo, hi = hole.bounds_m
    z = lo[2] + 0.003
    cable = np.array([[lo[0] - 0.02, centre[1], z], [hi[0] + 0.02, centre[1], z]])
    with pytest.raises(EncodingError) as info:
        encode(cable, g)
    message = str(info.value)
    assert "no cell holds the point between them" in message and "gap" in message
    points = re.findall(r"\[([-\d.e]+), ([-\d.e]+), ([-\d.e]+)\]", message)
    assert len(points) == 2 and points[0] != points[1]
