"""The README's map from Algorithm 1 to the code names files and functions that exist."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def reading_map() -> list[str]:
    """The lines of the code block under "Reading the code"."""
    text = (REPO / "README.md").read_text()
    section = text.split("## Reading the code", 1)[1]
    return section.split("```", 2)[1].strip().splitlines()


def test_every_file_and_name_in_the_reading_map_exists():
    pairs = []
    for line in reading_map():
        # "path  name, name.method; path  name" -> (path, [names]) per path on the line
        for path, names in re.findall(r"(lwail/[\w/]+\.py)((?:\s+[\w.]+,?)*)", line):
            source = (REPO / path).read_text()
            for name in re.findall(r"[\w.]+", names):
                for part in name.lstrip(".").split("."):
                    assert re.search(rf"^\s*(def|class) {part}\b", source, re.M), (path, part)
            pairs.append(path)
    assert len(pairs) >= 10  # the map was read, not skipped
