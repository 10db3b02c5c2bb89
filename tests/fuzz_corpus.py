"""Fuzzed inputs of every surface that reads user input (issue 14), for tests and benchmarks.

Each ``*_case(rng, ...)`` function makes one input from a :class:`random.Random`, as a mutation
of the bundled scenes and cables or as garbage; the ``*_CORPUS`` lists hold one input of each
class of inputs that once escaped as a non-``PolyrouteError`` or hung. ``tests/test_fuzz.py``
runs a few hundred of them per surface, ``benchmarks/fuzz_inputs.py`` ten thousand.
"""

from __future__ import annotations

import copy
import io
import json
import math
import random
import struct
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MESHES = ROOT / "meshes"
BASE_SCENES = ("nist_board", "two_level")
CABLE_FILES = sorted((MESHES / "nist_board").glob("*/*.csv"))


# --- TOML -------------------------------------------------------------------------------------


def to_toml(data: dict[str, Any]) -> str:
    """A TOML document for a mapping of scalars, lists, tables and arrays of tables."""
    lines: list[str] = []
    plain = {k: v for k, v in data.items() if not _is_table(v) and not _is_table_array(v)}
    lines += [f"{_key(k)} = {_value(v)}" for k, v in plain.items()]
    for key, value in data.items():
        if _is_table(value):
            lines.append(f"\n[{_key(key)}]")
            lines += [f"{_key(k)} = {_value(v)}" for k, v in value.items()]
        elif _is_table_array(value):
            for entry in value:
                lines.append(f"\n[[{_key(key)}]]")
                lines += [f"{_key(k)} = {_value(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def _is_table(value: Any) -> bool:
    return isinstance(value, dict)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _key(key: str) -> str:
    return key if key.replace("_", "").isalnum() and key.isascii() else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))


# --- scenes -----------------------------------------------------------------------------------

_BASES: dict[str, dict[str, Any]] = {}


def base_scene(name: str) -> dict[str, Any]:
    """A deep copy of a bundled scene's parsed TOML."""
    if name not in _BASES:
        _BASES[name] = tomllib.loads((MESHES / name / "scene.toml").read_text())
    return copy.deepcopy(_BASES[name])


def bad_value(rng: random.Random) -> Any:
    """A value of a wrong type, a degenerate or huge size, or a plausible one."""
    pool: list[Callable[[], Any]] = [
        lambda: ["a", "b"],
        lambda: [0.1, 0.1],
        lambda: [1],
        lambda: [],
        lambda: [[0.1, 0.2], [0.3]],
        lambda: {"x": 1.0},
        lambda: "0.1",
        lambda: "",
        lambda: rng.choice([True, False]),
        lambda: math.nan,
        lambda: rng.choice([math.inf, -math.inf]),
        lambda: 0,
        lambda: -1,
        lambda: rng.choice([1e-308, 5e-324, 1e-12, 1e-9, 1e-6, 1e-5]),
        lambda: rng.choice([1e308, 1e300, 1e6, 1e3, 50.0]),
        lambda: rng.choice([2**63 - 1, -(2**63), 10**18]),
        lambda: rng.choice([3, 5, 7, 15, 17, 257, 10**6, 10**9]),
        lambda: 10 ** rng.uniform(-9, 1),
        lambda: -(10 ** rng.uniform(-9, 1)),
        lambda: [10 ** rng.uniform(-9, 0) for _ in range(rng.choice([2, 3]))],
        lambda: [rng.uniform(-1, 1) for _ in range(3)],
        lambda: "x" * rng.choice([1, 200, 20_000]),
        lambda: rng.choice(["post", "box", "clip", "bridge", "mesh", "spring", "POST"]),
    ]
    return rng.choice(pool)()


def mutate_scene(data: dict[str, Any], rng: random.Random) -> dict[str, Any]:
    """One mutation of a parsed scene: a value replaced, a key dropped or added, fixtures."""
    fixtures = data.get("fixtures") if isinstance(data.get("fixtures"), list) else []
    tables = [
        t for t in ("board", "work_volume", "robot", "cable") if isinstance(data.get(t), dict)
    ]
    op = rng.random()
    if op < 0.55 and fixtures:
        fixture = rng.choice(fixtures)
        if isinstance(fixture, dict):
            keys = [*fixture, "sections", "size_m", "gap_m", "scale", "file", "tunnel"]
            fixture[rng.choice(keys)] = bad_value(rng)
    elif op < 0.75 and tables:
        table = data[rng.choice(tables)]
        keys = [*table] or ["height_m"]
        table[rng.choice(keys)] = bad_value(rng)
    elif op < 0.8:
        key = rng.choice([*data])
        data[key] = bad_value(rng)
    elif op < 0.85:
        target = rng.choice([data, *[t for t in [data.get(x) for x in tables]], *fixtures])
        if isinstance(target, dict) and target:
            del target[rng.choice([*target])]
    elif op < 0.9 and fixtures:
        count = rng.choice([2, 10, 300, 3000])
        extra = [copy.deepcopy(rng.choice(fixtures)) for _ in range(count)]
        for k, entry in enumerate(extra):
            if isinstance(entry, dict):
                entry["name"] = f"copy_{k}"
                entry["position_m"] = [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0]
        fixtures.extend(extra)
    elif op < 0.95 and fixtures:
        fixture = rng.choice(fixtures)
        if isinstance(fixture, dict):
            fixture["type"] = rng.choice(["post", "box", "clip", "bridge", "mesh"])
    else:
        data[rng.choice(["colour", "board", "fixtures"])] = bad_value(rng)
    return data


def mutate_text(text: str, rng: random.Random) -> bytes:
    """Byte-level damage: a flipped byte, a cut, inserted junk, a repeated line."""
    data = bytearray(text.encode())
    op = rng.randrange(5)
    if op == 0 and data:
        data[rng.randrange(len(data))] = rng.randrange(256)
    elif op == 1:
        del data[rng.randrange(len(data) + 1) :]
    elif op == 2:
        at = rng.randrange(len(data) + 1)
        junk = rng.choice([b"\r", b"\x00", b"\xff\xfe", b"[[[[", b"= =", b'"', "\u00e9".encode()])
        data[at:at] = junk
    elif op == 3:
        lines = bytes(data).split(b"\n")
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
        data = bytearray(b"\n".join(lines))
    else:
        data += b"\nx = " + b"[" * rng.choice([10, 1000, 100_000]) + b"\n"
    return bytes(data)


def mesh_bytes(rng: random.Random) -> tuple[str, bytes | None]:
    """A damaged, lying, huge, tiny or odd mesh file ``(name, bytes)``; ``None``: a folder."""
    original = (MESHES / "two_level" / "l_tunnel.stl").read_bytes()
    op = rng.randrange(9)
    if op == 0:
        return "l_tunnel.stl", original[: rng.randrange(len(original))]
    if op == 1:
        data = bytearray(original)
        for _ in range(rng.choice([1, 10, 100])):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return "l_tunnel.stl", bytes(data)
    if op == 2:  # a header that claims 10^9 triangles
        return "l_tunnel.stl", original[:80] + struct.pack("<I", 10**9) + original[84:]
    if op == 3:  # NaN vertices
        data = bytearray(original)
        data[84 + 12 : 84 + 16] = struct.pack("<f", math.nan)
        return "l_tunnel.stl", bytes(data)
    if op == 4:
        return "l_tunnel.stl", b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nendsolid"
    if op == 5:
        return "l_tunnel.stl", None
    if op == 6:
        return "x" * 300 + ".stl", original
    if op == 7:
        return "cube.off", b"OFF\n1000000000000 10 0\n0 0 0\n"
    return "cube.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 99\n"


def scene_case(rng: random.Random, folder: Path) -> Path:
    """Write one fuzzed scene (TOML and meshes) into ``folder``; returns the folder."""
    name = rng.choice(BASE_SCENES)
    data = base_scene(name)
    for _ in range(rng.choice([1, 1, 2, 3])):
        data = mutate_scene(data, rng)
    folder.mkdir(parents=True, exist_ok=True)
    mesh = MESHES / "two_level" / "l_tunnel.stl"
    (folder / "l_tunnel.stl").write_bytes(mesh.read_bytes())
    if name == "two_level" and rng.random() < 0.3:
        mesh_name, payload = mesh_bytes(rng)
        target = folder / mesh_name
        try:
            if payload is None:
                target.unlink()
                target.mkdir()
            else:
                target.write_bytes(payload)
        except OSError:  # a name too long for the file system: only the TOML names it
            pass
        fixtures = data.get("fixtures")
        for fixture in fixtures if isinstance(fixtures, list) else []:
            if isinstance(fixture, dict) and fixture.get("type") == "mesh":
                fixture["file"] = mesh_name
    try:
        text = to_toml(data)
    except (ValueError, RecursionError):
        text = "x = 1\n"
    payload_text = mutate_text(text, rng) if rng.random() < 0.2 else text.encode()
    (folder / "scene.toml").write_bytes(payload_text)
    return folder


def small_scene(rng: random.Random) -> dict[str, Any]:
    """A small scene of 1-4 primitives with random, often degenerate, sizes (for decompose)."""

    def size() -> float:
        if rng.random() < 0.1:  # degenerate: below the 1 mm a scene may hold
            return rng.choice([10 ** rng.uniform(-9, -3), 1e-308, 5e-324])
        return rng.choice([10 ** rng.uniform(-3, -1), 10 ** rng.uniform(-3, -2.5), 1e-3, 0.02])

    board = rng.choice([0.05, 0.2, 10 ** rng.uniform(-2, 0)])
    fixtures = []
    for k in range(rng.randint(1, 4)):
        kind = rng.choice(["post", "box", "clip", "bridge"])
        fixture: dict[str, Any] = {
            "name": f"f{k}",
            "type": kind,
            "position_m": [rng.uniform(-board / 2, board / 2) for _ in range(2)] + [0.0],
            "rpy_rad": [0.0, 0.0, rng.choice([0.0, rng.uniform(-3.2, 3.2), 1e-9, math.pi / 2])],
        }
        if kind == "post":
            fixture |= {"diameter_m": size(), "height_m": size(), "sections": rng.randint(3, 40)}
        elif kind == "box":
            fixture["size_m"] = [size(), size(), size()]
        elif kind == "clip":
            width, height = size() + 0.003, size() + 0.0011
            gap = rng.choice([0.001, width - 0.002, rng.uniform(0.001, width - 0.002)])
            base = rng.choice([0.001, height - 0.001, rng.uniform(0.001, height - 0.001)])
            fixture |= {"width_m": width, "gap_m": gap, "height_m": height, "base_m": base}
            fixture["depth_m"] = size()
        else:
            fixture |= {"span_m": size(), "height_m": size(), "depth_m": size()}
            fixture |= {"leg_m": size(), "deck_m": size()}
        fixtures.append(fixture)
    return {
        "board": {"size_m": [board, board * rng.uniform(0.1, 1.0)]},
        "work_volume": {"height_m": rng.choice([size(), 0.05, 0.1])},
        "fixtures": fixtures,
    }


# --- cables -----------------------------------------------------------------------------------


def base_points(rng: random.Random) -> np.ndarray:
    """The points of one bundled cable."""
    path = rng.choice(CABLE_FILES)
    rows = [r for r in path.read_text().splitlines() if r and not r.startswith("#")]
    values = [[float(v) for v in r.split(",")] for r in rows if r[0] in "-0123456789."]
    return np.array(values, dtype=float)


def npy_bytes(points: np.ndarray, rng: random.Random) -> bytes:
    """An .npy file of ``points``, often with a lying header, an odd dtype or damage."""
    op = rng.randrange(12)
    buffer = io.BytesIO()
    array: Any = points
    if op == 1:
        array = points.astype(rng.choice(["<f4", ">f8", "<i8", "|b1", "<c16", "<U8", "<f2"]))
    elif op == 2:
        array = points.reshape(-1)
    elif op == 3:
        array = points[:, :2]
    elif op == 4:
        array = np.zeros((0, 3)) if rng.random() < 0.5 else points[:1]
    elif op == 5:
        array = points.copy()
        array[rng.randrange(len(points)), rng.randrange(3)] = rng.choice([math.nan, math.inf])
    elif op == 6:
        array = np.zeros(len(points), dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    elif op == 7:
        array = np.asfortranarray(points)
    np.save(buffer, array, allow_pickle=False)
    data = buffer.getvalue()
    if op == 8:  # the header claims 10^12 points
        header = data[10 : 10 + struct.unpack("<H", data[8:10])[0]]
        shape = rng.choice(["(1000000000000, 3)", "(3000000, 3)", "(10, 3, 3)", "(-1, 3)", "()"])
        lie = header.replace(f"({len(points)}, 3)".encode(), shape.encode())
        lie = lie[: len(header)].ljust(len(header), b" ")[:-1] + b"\n"
        data = data[:10] + lie + data[10 + len(header) :]
    elif op == 9:
        data = data[: rng.randrange(len(data))]
    elif op == 10:
        data = bytearray(data)
        for _ in range(rng.choice([1, 5])):
            data[rng.randrange(min(len(data), 128))] = rng.randrange(256)
        data = bytes(data)
    elif op == 11:
        data = b"\x93NUMPY\x03\x00" + data[8:]
    return data


def csv_bytes(points: np.ndarray, rng: random.Random) -> bytes:
    """A CSV file of ``points`` with damaged, odd or non-finite rows."""
    rows = [",".join(repr(float(v)) for v in p) for p in points]
    for _ in range(rng.choice([0, 1, 2])):
        k = rng.randrange(len(rows))
        rows[k] = rng.choice(
            [
                "nan,0,0",
                "inf,0,0",
                "1e999,0,0",
                "1,2",
                "1,2,3,4",
                "a,b,c",
                "1_0,2,3",
                "\u0661,2,3",
                "0x10,1,1",
                "1,,2",
                "1;2;3",
                "1\r2,3,4",
                "",
                "# comment",
                "x,y,z",
                "9" * 400 + ",1,1",
            ]
        )
    text = rng.choice(["\n", "\r\n", "\r"]).join(rows)
    if rng.random() < 0.1:
        text = "\ufeff" + text
    data = text.encode()
    if rng.random() < 0.1:
        data = data[: rng.randrange(len(data) + 1)] + rng.choice([b"\xff", b"\x00", b""])
    return data


def json_bytes(points: np.ndarray, rng: random.Random) -> bytes:
    """A JSON file of ``points``: plain, wrapped, deep, huge numbers, booleans, garbage."""
    listed: Any = points.tolist()
    op = rng.randrange(12)
    if op == 1:
        return json.dumps({"points": listed}).encode()
    if op == 2:
        depth = rng.choice([100, 5000, 200_000])
        return ("[" * depth + "]" * depth).encode()
    if op == 3:
        return f"[[{'9' * rng.choice([30, 400, 5000])}, 0, 0], [0, 0, 0]]".encode()
    if op == 4:
        return json.dumps([[True, False, True]] + listed).encode()
    if op == 5:
        return ("[[NaN, 0, 0]," + json.dumps(listed)[1:]).encode()
    if op == 6:
        return ("[[1e999, 0, 0]," + json.dumps(listed)[1:]).encode()
    if op == 7:
        return json.dumps({"pts": listed}).encode()
    if op == 8:
        return json.dumps([[["1", "2", "3"]]]).encode()
    if op == 9:
        return json.dumps(listed)[: rng.randrange(len(json.dumps(listed)))].encode()
    if op == 10:
        return json.dumps([listed, listed]).encode()
    if op == 11:
        return json.dumps("points").encode()
    return json.dumps(listed).encode()


def cable_case(rng: random.Random, folder: Path) -> Path:
    """Write one fuzzed cable file (or an odd path) into ``folder``; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    points = base_points(rng)
    if rng.random() < 0.3:
        points = points * rng.choice([1e-9, 1.0, 1e6, 1e300]) + rng.uniform(-1, 1)
    op = rng.random()
    if op < 0.05:
        return folder / ("c" * 300 + ".csv")
    if op < 0.08:
        (folder / "dir.json").mkdir(exist_ok=True)
        return folder / "dir.json"
    if op < 0.1:
        return folder / "missing.npy"
    if op < 0.12:
        path = folder / "cable.txt"
        path.write_text("1,2,3\n")
        return path
    suffix = rng.choice([".npy", ".csv", ".json"])
    maker = {".npy": npy_bytes, ".csv": csv_bytes, ".json": json_bytes}[suffix]
    path = folder / f"cable{suffix}"
    path.write_bytes(maker(points, rng))
    return path


def points_case(rng: random.Random) -> Any:
    """Points for ``encode``: a bundled cable moved or damaged, or an odd object."""
    points = base_points(rng)
    op = rng.randrange(14)
    if op == 0:
        return points.tolist()
    if op == 1:
        return points * rng.choice([1e-12, 1e3, 1e300])
    if op == 2:
        return points + np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-1, 1)])
    if op == 3:
        bad = points.copy()
        bad[rng.randrange(len(bad))] = rng.choice([math.nan, math.inf, -math.inf])
        return bad
    if op == 4:
        return np.repeat(points[:1], rng.choice([2, 50]), axis=0)
    if op == 5:
        return points.astype(rng.choice([">f8", "<f4", "<i4", "|b1", "<c8", "<U4", "O"]))
    if op == 6:
        return points[:, :2]
    if op == 7:
        return [[True, 0.0, 0.0], [0.1, 0.0, 0.0]]
    if op == 8:
        return [[10**400, 0.0, 0.0], [0.0, 0.0, 0.0]]
    if op == 9:
        return rng.choice([None, "points", {"points": 1}, 3.0, [[]], [[1, 2, 3], [4, 5]]])
    if op == 10:
        return np.asfortranarray(points)[::-1]
    if op == 11:
        fine = np.linspace(points[0], points[-1], rng.choice([3, 1000, 100_000]))
        return fine + rng.gauss(0, 1e-3) * np.ones(3)
    if op == 12:
        return np.zeros((rng.choice([2_000_001, 3]), 3))
    return points


def encode_options(rng: random.Random) -> dict[str, Any]:
    """Keyword arguments of ``EncodeOptions`` (mostly defaults, sometimes odd)."""
    if rng.random() < 0.7:
        return {}
    return rng.choice(
        [
            {"spacing_m": rng.choice([1e-9, 1e-5, 0.05, 10.0, 0.0, -1.0, math.nan])},
            {"method": rng.choice(["grid", "fcl"])},
            {"reduce_slack": False},
            {"max_refine_depth": rng.choice([0, 1, 60, 10**100, "3", 1e9, -5])},
            {"spacing_m": rng.choice(["0.01", [0.01], True, 1e-300])},
            {"fast_path": False},
        ]
    )


# --- routing and the batch CLI ----------------------------------------------------------------


def odd_entry(rng: random.Random) -> Any:
    """A vertex entry that is not a plain small integer."""
    return rng.choice(
        [
            -1.0,
            2.0,
            2.5,
            True,
            False,
            1e300,
            -1e300,
            math.nan,
            math.inf,
            10**30,
            2**63,
            -(2**63),
            -2,
            None,
            "3",
            [1],
            {"v": 1},
            np.int64(3),
            np.float64(3.0),
            np.float64(3.5),
            complex(1, 0),
        ]
    )


def sequence(rng: random.Random, odd: float = 0.05) -> list[Any]:
    """A vertex sequence, outside at the ends, an odd entry now and then."""
    n = rng.choice([0, 1, 2, 5, 12, 40, 300])
    body = [rng.randrange(-1, 60) for _ in range(n)]
    if n and rng.random() < 0.5:
        body = [-1, *body, -1]
    return [odd_entry(rng) if rng.random() < odd else v for v in body]


def route_case(rng: random.Random) -> tuple[Any, Any, dict[str, Any]]:
    """``(current, goal, kwargs)`` for ``plan_route``."""
    current: Any = sequence(rng)
    goal: Any = sequence(rng)
    if rng.random() < 0.01:  # a plan over MAX_CELLS alignment cells
        current, goal = list(range(10**5)), list(range(10**5, 0, -1))
    if rng.random() < 0.1:
        current = rng.choice(
            [None, "1 2", 7, np.array([1.0, 2.5]), np.array([[1, 2]]), {1: 2}, {3, 4}]
        )
    if rng.random() < 0.1:
        goal = tuple(goal) if rng.random() < 0.5 else np.array([*goal, None], dtype=object)
    kwargs: dict[str, Any] = {}
    if rng.random() < 0.5:
        kwargs["tunnels"] = rng.choice([sequence(rng, 0.1)[:5], 5, (), frozenset({3, 4})])
    if rng.random() < 0.3:
        kwargs["directed"] = rng.random() < 0.5
    if rng.random() < 0.3:
        kwargs["reduce_slack"] = rng.random() < 0.5
    return current, goal, kwargs


def _case_object(rng: random.Random) -> dict[str, Any]:
    case: dict[str, Any] = {"current": sequence(rng, 0.02), "goal": sequence(rng, 0.02)}
    if rng.random() < 0.3:
        case["tunnels"] = sequence(rng, 0.05)[:6]
    if rng.random() < 0.2:
        case["directed"] = rng.choice([True, False, 1, "yes", None])
    if rng.random() < 0.2:
        case["id"] = rng.choice([1, "a", None, [1, 2], {"k": [1]}, 1.5])
    if rng.random() < 0.05:
        case[rng.choice(["tunels", "Current", ""])] = 1
    if rng.random() < 0.05:
        del case[rng.choice(["current", "goal"])]
    return case


def batch_line(rng: random.Random) -> bytes:
    """One JSON Lines input line (no trailing newline): a case, damaged or garbage."""
    case = _case_object(rng)
    line = json.dumps(case, default=str).encode()
    op = rng.random()
    if op < 0.5:
        return line
    if op < 0.6:
        return line[: rng.randrange(len(line) + 1)]
    if op < 0.65:
        depth = rng.choice([100, 2000, 100_000])
        return b'{"current": ' + b"[" * depth + b"]" * depth + b', "goal": [1]}'
    if op < 0.7:
        digits = rng.choice([25, 400, 5000])
        return b'{"current": [' + b"9" * digits + b'], "goal": [1]}'
    if op < 0.75:
        value = rng.choice([b"-1.0", b"1e300", b"true", b"NaN", b"Infinity", b"-0", b"1E2"])
        return b'{"current": [' + value + b", 1], " + b'"goal": [1]}'
    if op < 0.8:
        at = rng.randrange(len(line) + 1)
        return (
            line[:at] + rng.choice([b"\r", b"\r\r", b"\x00", b"\x1e", b"\xff", b"\\"]) + line[at:]
        )
    if op < 0.85:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60))).replace(b"\n", b"")
    if op < 0.9:
        return rng.choice([b"[1, 2]", b"null", b"1", b'"x"', b"{}", b"{", b"}", b"\xef\xbb\xbf{}"])
    if op < 0.95:
        return b'{"current": [1], "goal": [1], "id": "' + "\u00e9\ud7ff".encode() + b'"}'
    return b'{"current": [1, 2], "goal": [2, 1], "id": ' + rng.choice([b"NaN", b"1e999"]) + b"}"


# --- the corpus: one input of each class that once escaped (issue 14) --------------------------


def _fixture_edit(index: int, **changes: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        data["fixtures"][index].update(changes)

    return edit


def _table_edit(table: str, **changes: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        data[table].update(changes)

    return edit


def _many_fixtures(data: dict[str, Any]) -> None:
    post = data["fixtures"][0]
    data["fixtures"] += [{**post, "name": f"p{k}"} for k in range(5000)]


#: ``(label, edit of the nist_board mapping)``: each a class of bad scene values.
SCENE_CORPUS: list[tuple[str, Callable[[dict[str, Any]], None]]] = [
    ("type is a list", _fixture_edit(0, type=["a", "b"])),
    ("height_m is a list", _fixture_edit(0, height_m=[0.1, 0.1])),
    ("diameter_m is a list of one", _fixture_edit(0, diameter_m=[1])),
    ("diameter_m is a string", _fixture_edit(0, diameter_m="0.01")),
    ("diameter_m is a boolean", _fixture_edit(0, diameter_m=True)),
    ("diameter_m is NaN", _fixture_edit(0, diameter_m=math.nan)),
    ("diameter_m is inf", _fixture_edit(0, diameter_m=math.inf)),
    ("diameter_m is 1e-308", _fixture_edit(0, diameter_m=1e-308)),
    ("diameter_m is 1e-9", _fixture_edit(0, diameter_m=1e-9)),
    ("height_m is 1e-308", _fixture_edit(0, height_m=1e-308)),
    ("diameter_m is 1e300", _fixture_edit(0, diameter_m=1e300)),
    ("sections is odd", _fixture_edit(0, sections=7)),
    ("sections is 10^9", _fixture_edit(0, sections=10**9)),
    ("sections is a float", _fixture_edit(0, sections=16.0)),
    ("sections is a boolean", _fixture_edit(0, sections=True)),
    ("sections is 2", _fixture_edit(0, sections=2)),
    ("position_m is a table", _fixture_edit(0, position_m={"x": 0.0})),
    ("position_m is huge", _fixture_edit(0, position_m=[1e300, 0.0, 0.0])),
    ("rpy_rad holds NaN", _fixture_edit(0, rpy_rad=[0.0, math.nan, 0.0])),
    ("name is a list", _fixture_edit(0, name=["p"])),
    ("tunnel is a string", _fixture_edit(0, tunnel="yes")),
    ("clip gap a hair under width", _fixture_edit(8, gap_m=0.03 - 1e-12)),
    ("clip base a hair under height", _fixture_edit(8, base_m=0.025 - 1e-12)),
    ("bridge span is 2^63", _fixture_edit(11, span_m=2**63)),
    ("board size_m is a string", _table_edit("board", size_m="0.38")),
    ("board size_m is a table", _table_edit("board", size_m={"x": 0.38})),
    ("board thickness 1e-308", _table_edit("board", thickness_m=1e-308)),
    ("work height is a boolean", _table_edit("work_volume", height_m=False)),
    ("work height 1e308", _table_edit("work_volume", height_m=1e308)),
    ("cable radius is a list", _table_edit("cable", radius_m=[0.003])),
    ("5000 fixtures", _many_fixtures),
]

#: ``(label, file name, contents)``: each a class of bad cable file; ``None`` makes a folder.
CABLE_CORPUS: list[tuple[str, str, bytes | None]] = []


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _lying_npy(shape: str) -> bytes:
    data = _npy(np.zeros((2, 3)))
    size = struct.unpack("<H", data[8:10])[0]
    header = data[10 : 10 + size].replace(b"(2, 3)", shape.encode())
    header = header.rstrip(b"\n").ljust(size - 1, b" ")[: size - 1] + b"\n"
    return data[:10] + header + data[10 + size :]


CABLE_CORPUS += [
    ("npy header claims 10^12 x 3 points", "big.npy", _lying_npy("(1000000000000, 3)")),
    ("npy header claims 10^6 x 3, data for 2", "short.npy", _lying_npy("(1000000, 3)")),
    ("npy of booleans", "bool.npy", _npy(np.ones((3, 3), dtype=bool))),
    ("npy of complex", "complex.npy", _npy(np.ones((3, 3), dtype=complex))),
    ("npy of strings", "str.npy", _npy(np.array([["a", "b", "c"]] * 3))),
    ("npy structured", "rec.npy", _npy(np.zeros(3, dtype=[("x", "f8"), ("y", "f8")]))),
    ("npy of one dimension", "flat.npy", _npy(np.zeros(9))),
    ("npy with NaN", "nan.npy", _npy(np.array([[0, 0, 0], [np.nan, 0, 0]]))),
    ("npy version 3", "v3.npy", b"\x93NUMPY\x03\x00" + _npy(np.zeros((2, 3)))[8:]),
    ("npy garbage", "junk.npy", b"\x93NUMPY\x01\x00\xff\xff{{{{"),
    ("csv NaN", "nan.csv", b"nan,0,0\n1,0,0\n"),
    ("csv 1e999", "inf.csv", b"1e999,0,0\n1,0,0\n"),
    ("csv huge integer", "big.csv", b"9" * 5000 + b",0,0\n1,0,0\n"),
    ("csv unicode digits", "arabic.csv", "0,0,0\n\u0661,0,0\n1,0,0\n".encode()),
    ("csv underscores", "under.csv", b"0,0,0\n1_0,0,0\n1,0,0\n"),
    ("csv not UTF-8", "latin.csv", b"\xff\xfe1,0,0\n"),
    ("json deep nesting", "deep.json", b"[" * 100_000 + b"]" * 100_000),
    ("json huge integer", "bigint.json", b"[[" + b"9" * 400 + b", 0, 0], [0, 0, 0]]"),
    ("json 5000-digit integer", "bigger.json", b"[[" + b"9" * 5000 + b", 0, 0], [0, 0, 0]]"),
    ("json NaN", "nan.json", b"[[NaN, 0, 0], [0, 0, 0]]"),
    ("json booleans", "bool.json", b"[[true, false, true], [0, 0, 0]]"),
    ("json strings", "str.json", b'[["1", "2", "3"], [0, 0, 0]]'),
    ("json object without points", "pts.json", b'{"pts": [[0, 0, 0], [1, 1, 1]]}'),
    ("json ragged", "ragged.json", b"[[0, 0, 0], [1, 1]]"),
    ("a 300-character file name", "c" * 300 + ".csv", b"0,0,0\n1,1,1\n"),
    ("a directory", "folder.csv", None),
    ("csv one line of 10^6 fields", "wide.csv", b"1," * 10**6 + b"1\n0,0,0\n"),
    ("csv 3 million empty lines", "empty.csv", b"\n" * 3_000_000),
    ("json 7 million values", "many.json", b"[" + b"0," * 7 * 10**6 + b"0]"),
]

#: ``(label, current, goal)``: vertex entries that are not integers, or too large.
ROUTE_CORPUS: list[tuple[str, Any, Any]] = [
    ("-1.0", [-1.0, 1, -1], [-1, 1, -1]),
    ("True", [True, 1], [1]),
    ("1e300 in a short sequence", [1e300, 1], [1, 2]),
    ("1e300 in a long sequence", [1e300] * 20, [1] * 20),
    ("10^30 in a long sequence", [10**30] * 20, [1] * 20),
    ("2^63 in a long sequence", [2**63] * 20, [1] * 20),
    ("-2^63", [-(2**63)], [1]),
    ("None", None, [1]),
    ("a string", "1 2", [1]),
    ("NaN", [math.nan], [1]),
    ("nested", [[1]], [1]),
    ("float array", np.array([1.5, 2.0]), [1]),
    ("a 10^5 x 10^5 plan", list(range(10**5)), list(range(10**5, 0, -1))),
]

#: ``(label, EncodeOptions keyword arguments)``: option values of a wrong type or range.
OPTIONS_CORPUS: list[tuple[str, dict[str, Any]]] = [
    ("spacing_m is a string", {"spacing_m": "0.01"}),
    ("spacing_m is a list", {"spacing_m": [0.01]}),
    ("spacing_m is a boolean", {"spacing_m": True}),
    ("spacing_m is 1e-300", {"spacing_m": 1e-300}),
    ("max_refine_depth is 10^100", {"max_refine_depth": 10**100}),
    ("max_refine_depth is a string", {"max_refine_depth": "3"}),
    ("max_refine_depth is a float", {"max_refine_depth": 1e9}),
    ("reduce_slack is None", {"reduce_slack": None}),
]

#: ``(label, path-like argument)`` of the readers: objects that are not paths.
NOT_PATHS: list[tuple[str, Any]] = [("None", None), ("an int", 5), ("bytes", b"nist_board")]

#: ``time_limit_s`` values that are not a positive number of seconds.
BAD_TIME_LIMITS: list[Any] = [math.nan, -1.0, 0, "5", True]

#: ``(label, line)`` of the batch CLI, each a class of bad line.
BATCH_CORPUS: list[tuple[str, bytes]] = [
    ("deep nesting", b'{"current": ' + b"[" * 100_000 + b"]" * 100_000 + b', "goal": [1]}'),
    ("a 5000-digit number", b'{"current": [' + b"9" * 5000 + b'], "goal": [1]}'),
    ("1e300", b'{"current": [1e300, 1], "goal": [1]}'),
    ("-1.0", b'{"current": [-1.0, 1, -1], "goal": [-1, 1, -1]}'),
    ("true", b'{"current": [true, 1], "goal": [1]}'),
    ("a bare CR inside", b'{"current": [1, 2],\r "goal": [2, 1]}'),
    ("a bare CR in a string", b'{"current": [1], "goal": [1], "id": "a\rb"}'),
    ("NaN id", b'{"current": [1], "goal": [1], "id": NaN}'),
    ("not UTF-8", b'{"current": [1], "goal": [1], "id": "\xff"}'),
    ("a 2 MiB line", b'{"current": [' + b"1, " * (2**20) + b'1], "goal": [1]}'),
    ("a 10^5 x 10^5 plan", json.dumps({"current": [1] * 10**5, "goal": [2] * 10**5}).encode()),
    ("a NUL byte", b'{"current": [1],\x00 "goal": [1]}'),
    ("a lone surrogate", b'{"current": [1], "goal": [1], "id": "\\ud800"}'),
    ("an empty line", b""),
    ("a blank line", b" \t "),
    ("a lone CR", b"\r"),
    ("a form feed", b"\x0c"),
]
