"""The README's "Play with the shipped policy" section: near the top, three command lines
that the commands' own parsers accept (eval, play on / off with a video, deploy check),
and the figures it quotes are those of the shipped results; the main-commands table shows
``--policy`` beside ``--checkpoint``. Text only: no simulator."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
POLICY = "policies/Sit-And-Squat"


def section(heading: str) -> str:
    start = README.index(f"\n## {heading}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end]


def test_the_section_comes_before_the_tests_and_its_commands_parse() -> None:
    from contactmimic.cli import deploy_check, play
    from contactmimic.cli import eval as cm_eval

    text = section("Play with the shipped policy")
    assert README.index(text) < README.index("\n## Install and run the tests\n")
    (block,) = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    lines = block.strip().splitlines()
    assert len(lines) == 3
    commands = [shlex.split(c) for line in lines for c in line.split("&&")]
    assert [c[0] for c in commands] == ["cm-eval", "cm-play", "cm-play", "cm-deploy-check"]
    parsers = {"cm-eval": cm_eval.build_parser(), "cm-play": play.build_parser(),
               "cm-deploy-check": deploy_check.build_parser()}
    parsed = [parsers[c[0]].parse_args(c[1:]) for c in commands]
    assert all(str(a.policy) == POLICY for a in parsed)
    assert [(a.contact, bool(a.video)) for a in parsed[1:3]] == [("on", True), ("off", True)]


def test_the_quoted_figures_are_the_shipped_results() -> None:
    text = " ".join(section("Play with the shipped policy").split())
    result = json.loads((REPO / POLICY / "eval" / "results.json").read_text())
    assert f"{result['episodes']} episodes per set" in text
    near_on, near_off = result["sets"]["near_on"], result["sets"]["near_off"]
    for m in (near_on, near_off):
        bodies = m["contact_bodies"]
        assert f"{bodies['mean']:.2f} ± {bodies['std']:.2f} bodies" in text
        assert f"{m['contact_impulse_Ns']['mean']:.2f} N s" in text
    assert (f"MPJPE {near_on['mpjpe_cm']['mean']:.2f} and {near_off['mpjpe_cm']['mean']:.2f} "
            "cm") in text
    assert f"(the clip's own labels: {result['ref_contact_bodies']['near_on']:.2f})" in text
    assert max(m["failure_rate"]["mean"] for m in result["sets"].values()) == 0.0
    assert "no failures" in text


def test_the_table_shows_policy_and_every_shipped_folder_is_named() -> None:
    rows = [ln for ln in README.splitlines() if ln.startswith("| `cm-eval --checkpoint")]
    assert len(rows) == 1 and "`cm-eval --policy policies/<Task>`" in rows[0]
    assert "not in the repository yet" not in " ".join(README.split())
    for folder in sorted((REPO / "policies").iterdir()):
        assert f"policies/{folder.name}/" in README
