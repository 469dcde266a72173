"""``race tracks``: list the shipped tracks; draw them into a PNG.

The preview of each track is :meth:`racing.render.topdown.TopDownMap.preview`: the
road with driving-direction arrows and the index of every 10th waypoint (the indices
a reward's ``closest_waypoints`` name)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from racing.errors import RacingError
from racing.experiment.cli.command import SubParsers, add_command

HELP = "list the shipped tracks (the project's and DeepRacer's); draw any of them"
DESCRIPTION = """\
List the shipped tracks: the project's own and DeepRacer's 127 route
files, each selectable by name (--set env.track=NAME). Give names to list or draw
only those."""


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    tr = add_command(sub, "tracks", HELP, DESCRIPTION)
    tr.add_argument("names", nargs="*", metavar="NAME", help="tracks to list / draw (default all)")
    tr.add_argument(
        "--preview",
        type=Path,
        metavar="OUT.png",
        help="draw the tracks (direction arrows, every 10th waypoint index) into a PNG or JPEG",
    )


#: Image formats the preview is written in (OpenCV picks the encoder by the suffix).
PREVIEW_SUFFIXES = (".png", ".jpg", ".jpeg")


def check_preview_path(path: Path) -> None:
    """One line for a preview file OpenCV cannot encode (no or another suffix)."""
    if path.suffix.lower() not in PREVIEW_SUFFIXES:
        got = repr(path.suffix) if path.suffix else "no extension"
        raise RacingError(
            f"--preview {path}: {got}; give an image file ending in {', '.join(PREVIEW_SUFFIXES)}"
        )


def run(args: argparse.Namespace) -> int:
    """``race tracks``: list the shipped tracks; ``--preview`` writes a strip of their maps."""
    from racing.sim.track import (
        deepracer_track_names,
        get_track,
        route_summary,
        shipped_track_names,
        shipped_track_path,
        track_summary,
    )

    if args.preview is not None:
        check_preview_path(args.preview)  # before the listing: nothing half done
    names = args.names or shipped_track_names()
    deepracer = set(deepracer_track_names())
    # The listing reads the shipped files' numbers without building their tracks (the
    # tests load every shipped file in full); a route file by path is loaded and
    # validated, as training would; a preview needs the built tracks anyway.
    tracks: list[Any] = []
    rows = []
    for n in names:
        shipped = shipped_track_path(n)
        if shipped is not None and args.preview is None:
            rows.append(route_summary(shipped))
        else:
            tracks.append(get_track(n))
            rows.append(track_summary(tracks[-1]))
    width = max(16, *(len(r.name) + 2 for r in rows))
    print(f"{'track':<{width}}{'length m':>9}{'width m':>12}{'waypoints':>10}  loop    source")
    for r in rows:
        span = f"{r.min_width:.2f}-{r.max_width:.2f}"
        source = "deepracer" if r.name in deepracer else "project"
        loop = "closed" if r.closed else "open"
        print(f"{r.name:<{width}}{r.length:>9.1f}{span:>12}{r.waypoints:>10}  {loop:<6}  {source}")
    if args.preview is not None:
        image = _track_mosaic(tracks)
        try:
            args.preview.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RacingError(f"--preview {args.preview}: {exc.strerror or exc}") from None
        if not cv2_imwrite(args.preview, image):
            raise RacingError(f"--preview {args.preview}: could not write it")
        print(f"preview: {args.preview} ({image.shape[1]}x{image.shape[0]})")
    return 0


def cv2_imwrite(path: Path, image: Any) -> bool:
    import cv2

    try:
        return bool(cv2.imwrite(str(path), image))
    except cv2.error:  # an unwritable path or encoder failure: the caller says which file
        return False


def _track_mosaic(tracks: list[Any]) -> Any:
    """Top-down tiles of the tracks, named, in rows of at most 8 (one row for a few)."""
    import cv2
    import numpy as np

    from racing.render.topdown import TopDownMap

    size = 360 if len(tracks) <= 8 else 240
    tiles = []
    for t in tracks:
        tile = TopDownMap(t, size=size).preview()
        scale = 0.7 if size >= 360 else 0.45
        cv2.putText(
            tile, t.name, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 2, cv2.LINE_AA
        )
        tiles.append(tile)
    cols = min(8, len(tiles))
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (-len(tiles) % cols)
    rows = [np.concatenate(tiles[k : k + cols], axis=1) for k in range(0, len(tiles), cols)]
    return np.concatenate(rows, axis=0)
