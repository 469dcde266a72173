"""Where the tests' data lives: only what the project ships (a user's clone has nothing beside it)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: The documentation pages (docs/*.md) and the measurements behind them (docs/results/).
DOCS = REPO / "docs"
TRACKS = REPO / "tracks"
#: The 127 DeepRacer route files the project ships (tracks/deepracer/, Apache-2.0).
DEEPRACER_ROUTES = TRACKS / "deepracer"
#: Closed real DeepRacer tracks of several shapes, driven round by the tests.
CLOSED_REAL_TRACKS = [
    "reinvent_base",
    "reInvent2019_track",
    "Oval_track",
    "Bowtie_track",
    "2022_summit_speedway",
]
