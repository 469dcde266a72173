"""Time loading generated route files of many rows; prints one JSON object.

The route is a wavy loop (an ellipse of 60 x 40 m with a three-lobed wiggle),
1.07 m wide like DeepRacer's tracks, sampled at N rows, saved with numpy.save
and loaded with :func:`racing.sim.track.load_track` (all validation included).

    PYTHONPATH=$PWD python -m benchmarks.bench_track_load --rows 5000 20000 200000
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from racing.sim.track import load_track


def wavy_loop(rows: int, width: float = 1.07) -> NDArray[np.float64]:
    """A closed (rows, 6) route: the last row repeats the first."""
    theta = np.linspace(0.0, 2.0 * np.pi, rows)
    radius = 1.0 + 0.1 * np.sin(3.0 * theta)
    center = np.stack([60.0 * radius * np.cos(theta), 40.0 * radius * np.sin(theta)], axis=1)
    center[-1] = center[0]
    tangent = np.gradient(center, axis=0)
    tangent[0] = tangent[-1] = center[1] - center[-2]
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    # Counter-clockwise: the inner border is on the left.
    inner = center + 0.5 * width * left
    outer = center - 0.5 * width * left
    return np.concatenate([center, inner, outer], axis=1)


def figure_eight(rows: int = 204) -> NDArray[np.float64]:
    """A closed (rows, 6) route whose centre line crosses itself (the loader refuses it)."""
    theta = np.linspace(0.0, 2.0 * np.pi, rows)
    center = np.stack([10.0 * np.sin(theta), 5.0 * np.sin(2.0 * theta)], axis=1)
    tangent = np.gradient(center, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    data = np.concatenate([center, center + 0.4 * left, center - 0.4 * left], axis=1)
    data[-1] = data[0]
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[5_000, 20_000, 200_000])
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for rows in args.rows:
            path = Path(tmp) / f"loop_{rows}.npy"
            np.save(path, wavy_loop(rows))
            start, cpu = time.perf_counter(), time.process_time()
            track = load_track(path)
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
            results.append(
                {
                    "rows": rows,
                    "load_s": round(seconds, 3),
                    "load_cpu_s": round(cpu, 3),
                    "length_m": round(track.length, 3),
                }
            )
    print(
        json.dumps(
            {
                "benchmark": "load_track on a generated wavy loop",
                "results": results,
                "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared)",
                "load_avg_1min": round(os.getloadavg()[0], 2),
                "command": "PYTHONPATH=$PWD python -m benchmarks.bench_track_load --rows "
                + " ".join(map(str, args.rows)),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
