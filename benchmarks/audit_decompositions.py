"""Independent audit of every decomposition backend on work cells (issue 13, item 6).

Run: ``python benchmarks/audit_decompositions.py [SCENE ...] [--backend corners ...]``. A SCENE
is a bundled name or a path (a folder or its ``scene.toml``); default: every bundled scene.
Each scene is decomposed cold (an empty temporary cache) by each backend, then checked against
its own fixture meshes with the helpers of ``tests/audit.py``: cells that straddle a fixture,
free space in no cell, tunnel flags against upward rays, cells thinner than 1 mm, and the
scene's crafted cable pairs that encode wrongly. ``--details`` lists what failed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

import audit  # noqa: E402
from machine import describe  # noqa: E402

import polyroute  # noqa: E402
from polyroute.decomposition import BACKENDS, decompose  # noqa: E402
from polyroute.errors import PolyrouteError  # noqa: E402
from polyroute.graph import build_graph  # noqa: E402
from polyroute.scene import available_scenes, load_scene  # noqa: E402

COLUMNS = (
    f"{'backend':<8} {'scene':<11} {'cells':>5} {'cold s':>7} {'straddle':>8} {'uncovered':>9} "
    f"{'tunnel err':>10} {'of pts':>6} {'thin':>5} {'pairs wrong':>11}"
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", help="bundled names or paths (default: bundled)")
    parser.add_argument("--backend", action="append", choices=BACKENDS, help="repeatable")
    parser.add_argument("--points-per-cell", type=int, default=2000)
    parser.add_argument("--free-points", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--details", action="store_true", help="list the failing cases")
    args = parser.parse_args()
    print(describe())
    print(f"polyroute: {Path(polyroute.__file__).parent}")
    print()
    print(COLUMNS)
    details: list[str] = []
    for name in args.scenes or available_scenes():
        scene = load_scene(name)
        for backend in args.backend or BACKENDS:
            with tempfile.TemporaryDirectory() as cache:
                start = time.perf_counter()
                try:
                    d = decompose(scene, backend=backend, cache_dir=cache)
                except PolyrouteError as exc:
                    print(f"{backend:<8} {scene.name:<11} raised {type(exc).__name__}: {exc}")
                    continue
                cold_s = time.perf_counter() - start
            result = audit.audit(
                scene,
                d,
                build_graph(d, scene),
                points_per_cell=args.points_per_cell,
                free_points=args.free_points,
                seed=args.seed,
            )
            wrong = [p for p in result.pairs if not p.right]
            print(
                f"{backend:<8} {scene.name:<11} {result.cells:>5} {cold_s:>7.1f} "
                f"{result.straddle_count:>8} {result.uncovered:>9.2%} {result.tunnel.errors:>10} "
                f"{result.tunnel.checked:>6} {result.thin:>5} "
                f"{len(wrong):>5} of {len(result.pairs):>2}",
                flush=True,
            )
            where = f"{backend} {scene.name}"
            details += [f"{where}: cell {k} straddles a fixture" for k in result.straddling]
            details += [f"{where}: cell {k}'s free part is split" for k in result.split_free_parts]
            if result.tunnel.errors:
                t = result.tunnel
                details.append(
                    f"{where}: tunnel flags: {t.missed} points under material in non-tunnel "
                    f"cells, {t.spurious} points under nothing in tunnel cells; cells "
                    f"{list(t.wrong_cells)}"
                )
            details += [f"{where}: pair '{p.name}' wrong: {p.detail}" for p in wrong]
    print()
    print(
        f"straddle: cells deeper than {audit.STRADDLE_DEPTH_M * 1e3:g} mm in a fixture, or "
        f"{audit.STRADDLE_FRACTION:.0%} of them inside one (corners: cells whose free part is "
        f"not one piece); uncovered: free samples in no cell (target < "
        f"{audit.UNCOVERED_TARGET:.1%}); thin: cells under {audit.THIN_CELL_M * 1e3:g} mm"
    )
    if args.details and details:
        print()
        print("\n".join(details))
    return 0


if __name__ == "__main__":
    sys.exit(main())
