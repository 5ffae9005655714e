"""The library names no G1 body or joint: the robot's names come from its config
(``RobotCfg``, filled by ``robots/g1/``), the recipes' from ``tasks/<family>/config/g1/``.

The names are the bodies and joints of the G1's MJCF (``robots/g1/g1.xml``, parsed as XML:
no MuJoCo). Every module of ``src/contactmimic`` is read as text: a name with an underscore
(``torso_link``, ``left_hip_pitch_joint``) is found anywhere, comments and docstrings
included; a plain word (``pelvis``, also the word for the human bone) only quoted, as a
string or a code span (``"pelvis"``, ``'pelvis'``, ````pelvis````). The few that stay are
listed in ``KNOWN`` with how often and why: a new one fails here, and so does a listed one
that is gone.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "contactmimic"
MJCF = REPO / "robots" / "g1" / "g1.xml"

KNOWN = {
    ("src/contactmimic/retarget/keypoints.py", "pelvis"): (
        1, "ROOT_KEYPOINT: the human marker set's root keypoint, a keypoint name"),
}
"""(file, name) -> (occurrences, why it stays)."""


def g1_names(mjcf: Path = MJCF) -> set[str]:
    """The G1's body and joint names (the free joint's too), from its MJCF."""
    root = ET.parse(mjcf).getroot()
    return {e.get("name", "") for tag in ("body", "joint", "freejoint")
            for e in root.iter(tag)} - {""}


def _pattern(names: set[str]) -> re.Pattern[str]:
    words = "|".join(sorted((re.escape(n) for n in names if "_" in n), key=len, reverse=True))
    plain = "|".join(sorted((re.escape(n) for n in names if "_" not in n), key=len,
                            reverse=True))
    return re.compile(rf"(?<![\w]){'(?:' + words + ')'}(?![\w])"
                      + (rf"|([\"'`])(?:{plain})\1" if plain else ""))


def name_literals(text: str, names: set[str]) -> list[str]:
    """Each G1 name the text holds (as the module docstring says), in order."""
    found = []
    for m in _pattern(names).finditer(text):
        found.append(m.group(0).strip("\"'`"))
    return found


def found_in_package(root: Path = PACKAGE) -> Counter[tuple[str, str]]:
    names = g1_names()
    counts: Counter[tuple[str, str]] = Counter()
    for path in sorted(root.rglob("*.py")):
        for name in name_literals(path.read_text(), names):
            counts[(str(path.relative_to(REPO)), name)] += 1
    return counts


def test_the_names_are_the_g1s() -> None:
    names = g1_names()
    assert {"pelvis", "torso_link", "left_hip_pitch_joint", "right_wrist_yaw_link"} <= names
    assert len(names) > 50


def test_the_library_names_no_g1_body_or_joint() -> None:
    counts = found_in_package()
    new = {k: n for k, n in counts.items()
           if k not in KNOWN or n != KNOWN[k][0]}
    assert not new, ("G1 body or joint names in the library (read them from RobotCfg, or "
                     "from robots/g1/): " + "; ".join(f"{f}: {name!r} x{n}"
                                                      for (f, name), n in sorted(new.items())))
    gone = sorted(set(KNOWN) - set(counts))
    assert not gone, f"no longer found, take them off KNOWN: {gone}"


def test_a_planted_name_is_found(tmp_path: Path) -> None:
    names = g1_names()
    planted = tmp_path / "src" / "mod.py"
    planted.parent.mkdir()
    planted.write_text('"""The pelvis of a person is prose."""\n'
                       'ROOT = "pelvis"\n'
                       'def f(m):\n    return m.body(\'torso_link\')  # the waist_yaw_joint\n'
                       'DOC = "the ``pelvis`` body"\n')
    assert name_literals(planted.read_text(), names) == [
        "pelvis", "torso_link", "waist_yaw_joint", "pelvis"]
    assert name_literals("left_hip_pitch_joints = my_torso_link_x", names) == []
