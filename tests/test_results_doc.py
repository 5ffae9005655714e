"""The results page of ``cm-eval --all --results-md`` (``eval/results_doc.py``) on results
written by hand: the paper's figures beside ours, ratios by hand, and a direction verdict
that turns when our difference turns."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from contactmimic.eval.paper import PAPER, base_motion, paper_key_joint, paper_motion
from contactmimic.eval.results_doc import direction_findings, results_page

SETS = ("near_on", "far_off", "near_off", "far_on")


def _result(task: str, bodies: dict[str, float], impulse: dict[str, float],
            checkpoint: Path) -> dict[str, Any]:
    def stat(v: float) -> dict[str, float]:
        return {"mean": v, "std": 0.1}

    sets = {s: {"contact_bodies": stat(bodies[s]), "contact_impulse_Ns": stat(impulse[s]),
                "key_joint_torque_Nm": stat(-3.0), "episode_impulse_Ns": stat(400 * impulse[s]),
                "mpjpe_cm": stat(5.0), "object_displacement_m": stat(float("nan")),
                "failure_rate": stat(0.05 if s != "far_on" else 0.25)} for s in SETS}
    return {"task": task, "checkpoint": str(checkpoint), "episodes": 16,
            "key_joint": "left_hip_pitch_joint",
            "trained": {"iterations": 1000, "num_envs": 4096, "device": "cuda"},
            "sets": sets, "ref_contact_bodies": {s: 1.2 for s in SETS},
            "set_keypoints": {s: s.split("_")[0] for s in SETS},
            "set_seeds": {s: i for i, s in enumerate(SETS)}}


def _on_off(on: float, off: float) -> dict[str, float]:
    return {"near_on": on, "near_off": off, "far_on": on, "far_off": off}


def test_paper_figures_are_the_appendix_ones() -> None:
    p = PAPER["Sit-And-Squat"]
    assert (p.sets["near_on"].contact_bodies, p.sets["near_off"].contact_bodies) == (
        (0.53, 0.51), (0.08, 0.22))
    assert (p.sets["near_on"].impulse[0], p.sets["near_off"].impulse[0]) == (2.18, 0.05)
    assert p.sets["far_on"].contact_bodies[0] == 0.81 and p.sets["near_on"].ref == 1.28
    assert p.ours_mpjpe == (5.6, 1.6) and p.beyondmimic["contact_bodies"] == (0.12, 0.24)
    assert p.no_aug["near_off"].contact_bodies == (0.46, 0.46)
    assert PAPER["Pick-Up-Box"].key == "displacement"
    assert len(PAPER) == 10 and all(set(m.sets) == set(SETS) for m in PAPER.values())
    assert paper_motion("Sit-And-Squat-No-Aug") is p
    assert base_motion("Pick-Up-Box-Keypoint-Only") == "Pick-Up-Box"
    assert paper_motion("Pick-Box-From-Table") is None  # not in the paper


def test_results_page_puts_the_paper_beside_ours(tmp_path: Path) -> None:
    policies = tmp_path / "policies"
    for task in ("Sit-And-Squat", "Sit-And-Squat-Keypoint-Only", "Sit-And-Squat-No-Aug"):
        (policies / task).mkdir(parents=True)
    (policies / "Sit-And-Squat" / "deploy").mkdir()
    (policies / "Sit-And-Squat" / "deploy" / "deploy.md").write_text(
        "# Deploy check: Sit-And-Squat\n\n| deploy row |\n")
    results = [
        _result("Sit-And-Squat", _on_off(0.60, 0.10), _on_off(2.0, 0.1),
                policies / "Sit-And-Squat" / "policy.pt"),
        _result("Sit-And-Squat-Keypoint-Only", _on_off(0.15, 0.15), _on_off(0.2, 0.2),
                policies / "Sit-And-Squat-Keypoint-Only" / "policy.pt"),
        _result("Sit-And-Squat-No-Aug", _on_off(0.50, 0.40), _on_off(1.5, 1.2),
                policies / "Sit-And-Squat-No-Aug" / "policy.pt")]
    md = tmp_path / "docs" / "results.md"
    page = results_page(results, md)
    assert page.count("## Sit-And-Squat\n") == 1  # the baselines are inside their motion
    assert "key torque at `left_hip_pitch_joint` (the paper's: hip)." in page
    assert "0.53 ± 0.51 | 1.28 | 2.18 ± 2.22 | 19.00 ± 7.50" in page  # the paper's near + on
    # on/off ratios by hand: ours 0.60 / 0.10 = 6.0x, 2.0 / 0.1 = 20.0x; the paper's
    # 0.53 / 0.08 = 6.6x, 2.18 / 0.05 = 43.6x; near + on / Ref 0.60 / 1.2 = 0.5x
    assert "| contact bodies, near + on / near + off | 6.0x | 6.6x |" in page
    assert "| impulse per step, near + on / near + off | 20.0x | 43.6x |" in page
    assert "| contact bodies near + on / Ref | 0.5x | 0.4x |" in page
    assert "| failure, worst set | 0.25 | - |" in page
    assert "| contact bodies | 0.15 | 0.60 | 0.12 ± 0.24 | 0.53 ± 0.51 |" in page
    assert "| No-Aug | 0.50 | 0.40 | 1.50 | 1.20 | 1.2x |" in page
    assert "| paper: No-Aug | 0.47 ± 0.50 | 0.46 ± 0.46 |" in page
    assert "### Deploy check\n\n`cm-deploy-check --policy " in page and "| deploy row |" in page
    assert "\n# Deploy check" not in page  # the check's own title is not a page title
    plots = md.parent / "results" / "Sit-And-Squat"
    assert sorted(p.name for p in plots.glob("*.png")) == [
        "arrows_contact_bodies.png", "arrows_contact_impulse_Ns.png",
        "arrows_key_joint_torque_Nm.png"]
    assert "](results/Sit-And-Squat/arrows_contact_bodies.png)" in page
    assert "does not match" not in page  # every difference points the paper's way


def test_every_motion_reports_the_torque_of_the_paper_key_joint() -> None:
    """cm-eval's key torque is read beside the paper's: the same joint (its "hip" is the
    left hip pitch, as its "L hip pitch"); the free-object motions report displacement."""
    from contactmimic.registry import get_task
    from contactmimic.robots.g1 import robot_cfg

    joints = robot_cfg().key_joints
    assert paper_key_joint("Sit-And-Squat-No-Aug", joints) == "left_hip_pitch_joint"
    assert paper_key_joint("Sit-On-Table", joints) == "waist_roll_joint"
    assert paper_key_joint("Pick-Up-Box", joints) is None
    assert paper_key_joint("Pick-Box-From-Table", joints) is None
    for motion in PAPER:
        joint = paper_key_joint(motion, joints)
        if joint is not None:
            for task in (motion, f"{motion}-Keypoint-Only", f"{motion}-No-Aug"):
                assert get_task(task).info["key_joint"] == joint, task


@pytest.mark.parametrize(("on", "off", "verdict"), [
    (0.60, 0.10, "higher (+0.50), paper higher (+0.45): matches the paper"),
    (0.10, 0.60, "lower (-0.50), paper higher (+0.45): does not match the paper"),
    (0.30, 0.31, "about equal (-0.01), paper higher (+0.45): does not match the paper")])
def test_direction_verdict_turns_with_our_difference(on: float, off: float, verdict: str,
                                                     tmp_path: Path) -> None:
    ours = _result("Sit-And-Squat", _on_off(on, off), _on_off(1.0, 0.1), tmp_path / "p.pt")
    lines = direction_findings(ours, PAPER["Sit-And-Squat"], None, None)
    bodies = [s for s in lines if s.startswith("Same keypoints") and "contact bodies" in s]
    assert bodies == [f"Same keypoints, label on minus off, contact bodies: ours {verdict}."]


def test_a_motion_the_paper_does_not_evaluate_says_so(tmp_path: Path) -> None:
    ours = _result("Pick-Box-From-Table", _on_off(0.6, 0.1), _on_off(1.0, 0.1), tmp_path / "p.pt")
    page = results_page([ours], tmp_path / "results.md")
    assert "The paper:" not in page and "the paper has no figure" in page


def test_far_sets_on_the_near_keypoints_are_named_and_counted_once(tmp_path: Path) -> None:
    """Sit-And-Squat has no far variant: its far sets run the near keypoints (cm-eval's
    ``set_keypoints``), each on its own episodes. The page says which sets repeat which and
    why, and label on minus off is one finding per figure, the far pair's beside it."""
    ours = _result("Sit-And-Squat", {"near_on": 0.6, "near_off": 0.1, "far_on": 0.5,
                                     "far_off": 0.2}, _on_off(1.0, 0.1), tmp_path / "p.pt")
    ours["set_keypoints"] = {s: "near" for s in SETS}
    page = results_page([ours], tmp_path / "results.md")
    assert ("far + off repeats near + off (the same keypoints, label off) and far + on "
            "repeats near + on (the same keypoints, label on)") in page
    assert "Each set runs episodes of its own" in page and "count each such pair once" in page
    lines = direction_findings(ours, PAPER["Sit-And-Squat"], None, None)
    assert len(lines) == 2 and not any(s.startswith("Far sets") for s in lines)
    assert lines[0] == ("Same keypoints, label on minus off, contact bodies: ours higher "
                        "(+0.50), paper higher (+0.45): matches the paper; the far sets, the "
                        "same keypoints on other episodes: ours +0.30, paper +0.80.")
    # a results.json from before cm-eval recorded the keypoints: told by the far sets' Ref
    del ours["set_keypoints"], ours["set_seeds"]
    page = results_page([ours], tmp_path / "results.md")
    assert "these rows replay the near rows' very episodes" in page
    assert "- Far sets" not in page
    far_clip = _result("Sit-Front-Table", _on_off(0.6, 0.1), _on_off(1.0, 0.1), tmp_path / "q.pt")
    far_clip["ref_contact_bodies"] = {**far_clip["ref_contact_bodies"], "far_on": 0.0,
                                      "far_off": 0.0}
    del far_clip["set_keypoints"]
    page = results_page([far_clip], tmp_path / "results.md")
    assert "repeats" not in page and page.count("- Far sets") == 2
