"""The result tables a newcomer reads: cm-eval's (a legend for the sets and Ref, the key
joint named, n given and no spread for one episode) and the deploy check's (the steps each
run ran and why it ended, and which cm-eval run its comparison rows come from)."""

from __future__ import annotations

from typing import Any

from contactmimic.deploy.check import report_table
from contactmimic.eval.report import LEGEND, comparison_table, controllability_table

SETS = ("near_on", "far_off", "near_off", "far_on")


def _result(episodes: int) -> dict[str, Any]:
    stat = {"mean": 0.5, "std": 0.0 if episodes == 1 else 0.25}
    metrics = ("contact_bodies", "contact_impulse_Ns", "key_joint_torque_Nm",
               "episode_impulse_Ns", "mpjpe_cm", "object_displacement_m", "failure_rate")
    return {"task": "Sit-And-Squat", "episodes": episodes, "key_joint": "left_hip_pitch_joint",
            "sets": {s: dict.fromkeys(metrics, stat) for s in SETS},
            "ref_contact_bodies": {"near_on": 1.28, "near_off": 1.28, "far_on": 0.0,
                                   "far_off": 0.0}}


def test_one_episode_shows_no_spread_and_says_n() -> None:
    table = controllability_table(_result(1))
    head = table.splitlines()[0]
    assert head.startswith("| set | n | contact bodies | Ref | ")
    assert "key torque (N m, left_hip_pitch_joint)" in head
    assert "±" not in table
    assert "| near + on | 1 | 0.50 | 1.28 | 0.50 |" in table
    assert "±" not in comparison_table([_result(1)], ("near_on",))


def test_several_episodes_show_mean_and_spread() -> None:
    table = controllability_table(_result(16))
    assert "| near + on | 16 | 0.50 ± 0.25 | 1.28 | 0.50 ± 0.25 |" in table


def test_the_legend_explains_the_sets_and_ref() -> None:
    for words in ("near / far", "far (inflated-geometry) variant", "on / off",
                  "Ref = bodies touching the target part in the clip's own labels",
                  "n = episodes per set", "the one value when n = 1"):
        assert words in LEGEND


def _deploy_row(labels: str, steps: list[int], failures: list[str]) -> dict[str, Any]:
    stat = {"mean": 0.5, "std": 0.1}
    metrics = dict.fromkeys(("contact_bodies", "contact_impulse_Ns", "mpjpe_cm",
                             "failure_rate", "object_displacement_m"), stat)
    return {"perturbation": "nominal", "labels": labels,
            "metrics": {**metrics, "steps": max(steps), "episode_steps": steps,
                        "steps_asked": 400, "failures": failures}}


def test_deploy_rows_say_the_steps_run_and_why_the_episode_ended() -> None:
    evaluation = {"episodes": 16, "max_steps": None,
                  "sets": {"near_on": {"contact_bodies": {"mean": 0.7, "std": 0.1}}}}
    table = report_table([_deploy_row("clip", [61], ["anchor height"]),
                          _deploy_row("off", [400, 120], ["body height"])], evaluation)
    lines = table.splitlines()
    assert lines[0].startswith("| run | labels | steps | ended | contact bodies |")
    assert lines[2].startswith("| deploy: nominal | clip | 61 of 400 | failed: anchor height |")
    assert lines[3].startswith("| cm-eval (16 episodes, whole clip) | near_on | - | - | 0.7 |")
    assert lines[4].startswith("| deploy: nominal | off | 120-400 of 400 | 1 of 2 failed: "
                               "body height |")
    capped = report_table([_deploy_row("clip", [10], [])], {**evaluation, "max_steps": 10})
    assert "| 10 of 400 | ran to the end |" in capped
    assert "| cm-eval (16 episodes, max 10 steps) | near_on |" in capped
