"""The mismatched-dynamics expert of Table 9: HalfCheetah with its torso halved (SMODICE).

Only the model file changes, so observation and action sizes stay 17 and 6 and the learner's
normal HalfCheetah-v5 accepts the expert's states.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import gymnasium.envs.mujoco

from lwail.io import write_text
from lwail.paths import cache_dir

_SOURCE = Path(gymnasium.envs.mujoco.__file__).parent / "assets" / "half_cheetah.xml"
_SCALE = 0.5


def _vec(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def _fmt(values: list[float]) -> str:
    return " ".join(f"{v:g}" for v in values)


def short_torso_text(source: Path = _SOURCE) -> str:
    """The HalfCheetah model with the torso capsule halved and everything on it moved in.

    The torso's fromto shrinks about its centre; the thighs hang from the torso's ends, so their
    attachment points scale with it; the head keeps its offset beyond the front end.
    """
    tree = ET.parse(source)
    torso = tree.find(".//body[@name='torso']")
    assert torso is not None, f"no torso body in {source}"
    capsule = torso.find("geom[@name='torso']")
    head = torso.find("geom[@name='head']")
    assert capsule is not None and head is not None, f"unexpected HalfCheetah model {source}"

    fromto = _vec(capsule.get("fromto", ""))
    old_front = fromto[3]
    capsule.set("fromto", _fmt([v * _SCALE for v in fromto]))
    head_pos = _vec(head.get("pos", ""))
    head_pos[0] += old_front * _SCALE - old_front
    head.set("pos", _fmt(head_pos))
    for leg in ("bthigh", "fthigh"):
        body = torso.find(f"body[@name='{leg}']")
        assert body is not None, f"no {leg} body in {source}"
        pos = _vec(body.get("pos", ""))
        pos[0] *= _SCALE
        body.set("pos", _fmt(pos))
    return ET.tostring(tree.getroot(), encoding="unicode") + "\n"


def short_torso_xml() -> Path:
    """Path of the short-torso model, written atomically into the cache on first use."""
    path = cache_dir() / "assets" / "half_cheetah_short_torso.xml"
    text = short_torso_text()
    # Rewrite only when the content differs (first use, or a gymnasium with another model).
    if not path.exists() or path.read_text() != text:
        write_text(path, text)
    return path
