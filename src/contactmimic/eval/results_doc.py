"""The results page of ``cm-eval --all DIR --results-md FILE``: every run's controllability
table beside the paper's, the BeyondMimic comparison (``<Motion>-Keypoint-Only``, trained
with no contact input or reward, against ``<Motion>``), the augmentation ablation
(``<Motion>-No-Aug``) with its arrow plots, the deploy check where a shipped folder has one,
and a paragraph per motion saying, figure by figure, where the direction matches the
paper's and where it does not."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from contactmimic.eval.paper import (
    PaperContact,
    PaperMotion,
    PaperSet,
    Stat,
    base_motion,
    paper_motion,
)
from contactmimic.eval.report import LEGEND, SET_LABELS, arrow_plots, controllability_table
from contactmimic.utils.text import plural

Result = dict[str, Any]


def _mean(r: Result, s: str, key: str) -> float:
    return float(r["sets"][s][key]["mean"])


def _diff(r: Result, on: str, off: str, key: str) -> float:
    """Our mean of ``key`` in set ``on`` minus that in set ``off``."""
    return _mean(r, on, key) - _mean(r, off, key)


def _paper_diff(sets: dict[str, PaperSet] | dict[str, PaperContact], on: str, off: str,
                attr: str) -> float:
    """The paper's mean of ``attr`` in set ``on`` minus that in set ``off``."""
    return float(getattr(sets[on], attr)[0] - getattr(sets[off], attr)[0])


def _stat(v: Stat | float | None, digits: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, tuple):
        return f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"
    return f"{v:.{digits}f}"


def _ratio(a: float, b: float) -> str:
    if a != a or b != b:  # nan
        return "-"
    if b <= 1e-9:
        return "∞" if a > 1e-9 else "-"
    return f"{a / b:.1f}x"


def paper_table(p: PaperMotion) -> str:
    """The paper's controllability rows for the motion (its T_A..T_D, our set names)."""
    key = "object disp. (m)" if p.key == "displacement" else f"key torque (N m, {p.key})"
    rows = ["| set | contact bodies | Ref | impulse per step (N s) | " + key + " |",
            "|---|---|---|---|---|"]
    for s, label in SET_LABELS.items():
        ps = p.sets[s]
        rows.append(f"| {label} | {_stat(ps.contact_bodies)} | {ps.ref:.2f} | "
                    f"{_stat(ps.impulse)} | {_stat(ps.key)} |")
    return "\n".join(rows)


def on_off_table(r: Result, p: PaperMotion | None) -> str:
    """Near + on against near + off (same keypoints, label flipped), ours and the paper's:
    the figures the contact-control claim rests on."""
    rows = ["| figure | ours | paper |", "|---|---|---|"]
    ref = float(r["ref_contact_bodies"]["near_on"])
    cb_on, cb_off = _mean(r, "near_on", "contact_bodies"), _mean(r, "near_off", "contact_bodies")
    im_on = _mean(r, "near_on", "contact_impulse_Ns")
    im_off = _mean(r, "near_off", "contact_impulse_Ns")
    pp = p.sets if p else None
    rows.append("| contact bodies, near + on / near + off | " + _ratio(cb_on, cb_off) + " | "
                + (_ratio(pp["near_on"].contact_bodies[0], pp["near_off"].contact_bodies[0])
                   if pp else "-") + " |")
    rows.append("| impulse per step, near + on / near + off | " + _ratio(im_on, im_off) + " | "
                + (_ratio(pp["near_on"].impulse[0], pp["near_off"].impulse[0]) if pp else "-")
                + " |")
    rows.append(f"| contact bodies near + on / Ref | {_ratio(cb_on, ref)} | "
                + (_ratio(pp["near_on"].contact_bodies[0], pp["near_on"].ref) if pp else "-")
                + " |")
    rows.append(f"| MPJPE near + on (cm) | {_mean(r, 'near_on', 'mpjpe_cm'):.2f} | "
                + (_stat(p.ours_mpjpe, 1) if p else "-") + " |")
    worst = max(_mean(r, s, "failure_rate") for s in SET_LABELS)
    rows.append(f"| failure, worst set | {worst:.2f} | - |")
    return "\n".join(rows)


def necessity_table(ours: Result, keypoint_only: Result, p: PaperMotion | None) -> str:
    """Near + on, the tracker without contact input (BeyondMimic's setting) against ours."""
    keys = [("contact_bodies", "contact bodies", "contact_bodies"),
            ("contact_impulse_Ns", "impulse per step (N s)", "impulse"),
            ("object_displacement_m", "obj. disp. (m)", "object_displacement"),
            ("mpjpe_cm", "MPJPE (cm)", "mpjpe")]
    rows = ["| figure (near + on) | Keypoint-Only | Ours | paper: BeyondMimic | paper: Ours |",
            "|---|---|---|---|---|"]
    for key, label, paper_key in keys:
        kp, us = _mean(keypoint_only, "near_on", key), _mean(ours, "near_on", key)
        if kp != kp and us != us:  # nan: no free object
            continue
        bm = p.beyondmimic.get(paper_key) if p else None
        if p is None:
            theirs = None
        elif paper_key == "mpjpe":
            theirs = p.ours_mpjpe
        elif paper_key == "object_displacement":
            theirs = p.sets["near_on"].key if p.key == "displacement" else None
        else:
            theirs = getattr(p.sets["near_on"], paper_key)
        rows.append(f"| {label} | {kp:.2f} | {us:.2f} | {_stat(bm)} | {_stat(theirs)} |")
    return "\n".join(rows)


def ablation_table(ours: Result, no_aug: Result, p: PaperMotion | None) -> str:
    rows = ["| run | near + on bodies | near + off bodies | near + on impulse | "
            "near + off impulse | bodies on/off |", "|---|---|---|---|---|---|"]
    for name, r in (("Ours", ours), ("No-Aug", no_aug)):
        v = [_mean(r, s, k) for k in ("contact_bodies", "contact_impulse_Ns")
             for s in ("near_on", "near_off")]
        rows.append(f"| {name} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} | {v[3]:.2f} | "
                    f"{_ratio(v[0], v[1])} |")
    if p:
        for name, sets in (("paper: Ours", p.sets), ("paper: No-Aug", p.no_aug)):
            on, off = sets["near_on"], sets["near_off"]
            rows.append(f"| {name} | {_stat(on.contact_bodies)} | {_stat(off.contact_bodies)} | "
                        f"{_stat(on.impulse)} | {_stat(off.impulse)} | "
                        f"{_ratio(on.contact_bodies[0], off.contact_bodies[0])} |")
    return "\n".join(rows)


SHARED_PAIRS = {"far_off": "near_off", "far_on": "near_on"}
"""A far set and the near set it repeats when it runs the near keypoints: same keypoints,
same label."""


def repeated_sets(r: Result) -> dict[str, str]:
    """The far sets of ``r`` that run the near keypoints (a motion without a far variant,
    ``eval/rollout.py`` ``set_spec``), each with the near set it repeats on other episodes.
    Results without ``set_keypoints`` (written before cm-eval recorded it) tell it by the
    far sets' Ref, which is 0 for far keypoints."""
    kinds = r.get("set_keypoints")
    if kinds is not None:
        return {f: n for f, n in SHARED_PAIRS.items() if kinds.get(f) == "near"}
    ref = r["ref_contact_bodies"]
    return {f: n for f, n in SHARED_PAIRS.items() if ref[f] > 0 and ref[f] == ref[n]}


def shared_keypoints_note(r: Result) -> str:
    """One paragraph naming the sets that share keypoints, and why (empty when none)."""
    rep = repeated_sets(r)
    if not rep:
        return ""
    pairs = " and ".join(
        f"{SET_LABELS[f]} repeats {SET_LABELS[n]} (the same keypoints, label "
        f"{n.split('_')[1]})" for f, n in rep.items())
    own = ("Each set runs episodes of its own (its own seed stream: `set_seeds` in "
           "results.json), as the paper evaluates its four sets, so these rows are a second "
           "sample of the near ones" if "set_seeds" in r else
           "This evaluation predates per-set seeds, so these rows replay the near rows' very "
           "episodes: a repeat")
    return (f"This motion has no far (inflated-geometry) variant (its no-contact version is "
            f"the object removed, as in the paper, whose Ref is the same in all four of its "
            f"rows), so its far sets run the near keypoints with the object kept: {pairs}. "
            f"{own}, not a further comparison: the directions below count each such pair "
            f"once.\n\n")


def _sign(d: float, tol: float) -> int:
    return 0 if abs(d) <= tol else (1 if d > 0 else -1)


def direction_findings(ours: Result, p: PaperMotion | None, keypoint_only: Result | None,
                       no_aug: Result | None) -> list[str]:
    """One sentence per comparison the paper draws: does our difference point the same way
    as the paper's? Differences within 0.02 bodies / 0.01 N s count as none. Where the far
    sets run the near keypoints (``repeated_sets``) label on minus off is one comparison,
    counted once, with the far sets' difference beside it."""
    out: list[str] = []

    def compare(what: str, ours_d: float, paper_d: float | None, tol: float,
                tail: str = "") -> None:
        a = _sign(ours_d, tol)
        word = {1: "higher", -1: "lower", 0: "about equal"}
        if paper_d is None:
            out.append(f"{what}: ours {word[a]} ({ours_d:+.2f}); the paper has no figure"
                       f"{tail}.")
            return
        b = _sign(paper_d, tol)
        verdict = "matches the paper" if a == b else "does not match the paper"
        out.append(f"{what}: ours {word[a]} ({ours_d:+.2f}), paper {word[b]} "
                   f"({paper_d:+.2f}): {verdict}{tail}.")

    shared = repeated_sets(ours).keys() == SHARED_PAIRS.keys()
    episodes = "other episodes" if "set_seeds" in ours else "the same episodes"
    for key, label, tol, attr in (("contact_bodies", "contact bodies", 0.02, "contact_bodies"),
                                  ("contact_impulse_Ns", "impulse per step", 0.01, "impulse")):
        near = (_diff(ours, "near_on", "near_off", key),
                _paper_diff(p.sets, "near_on", "near_off", attr) if p else None)
        if shared:  # the far pair repeats the near pair: one comparison, two samples
            paper_far = (f", paper {_paper_diff(p.sets, 'far_on', 'far_off', attr):+.2f}"
                         if p else "")
            compare(f"Same keypoints, label on minus off, {label}", *near, tol,
                    tail=f"; the far sets, the same keypoints on {episodes}: ours "
                         f"{_diff(ours, 'far_on', 'far_off', key):+.2f}{paper_far}")
            continue
        compare(f"Same keypoints, label on minus off, {label}", *near, tol)
        compare(f"Far sets, label on minus off, {label}",
                _diff(ours, "far_on", "far_off", key),
                _paper_diff(p.sets, "far_on", "far_off", attr) if p else None, tol)
    if keypoint_only is not None:
        d = _mean(ours, "near_on", "contact_bodies") - _mean(keypoint_only, "near_on",
                                                             "contact_bodies")
        bm = p.beyondmimic["contact_bodies"] if p else None
        pd = p.sets["near_on"].contact_bodies[0] - bm[0] if p and bm else None
        compare("Near + on contact bodies, ours minus the keypoint-only tracker", d, pd, 0.02)
    if no_aug is not None:
        d = (_diff(ours, "near_on", "near_off", "contact_bodies")
             - _diff(no_aug, "near_on", "near_off", "contact_bodies"))
        pd = (_paper_diff(p.sets, "near_on", "near_off", "contact_bodies")
              - _paper_diff(p.no_aug, "near_on", "near_off", "contact_bodies")) if p else None
        compare("On-off gap in contact bodies, ours minus No-Aug", d, pd, 0.02)
    return out


def _deploy_section(checkpoint: Path) -> str:
    """The shipped folder's deploy check (``cm-deploy-check --policy``), when it has one."""
    md = checkpoint.parent / "deploy" / "deploy.md"
    if not md.is_file():
        return ""
    body = [ln for ln in md.read_text().strip().splitlines() if not ln.startswith("# ")]
    return (f"### Deploy check\n\n`cm-deploy-check --policy {checkpoint.parent}` (plain "
            "MuJoCo, the ONNX policy):\n\n" + "\n".join(body).strip() + "\n\n")


def results_page(results: list[Result], md_path: Path) -> str:
    """The whole page; arrow plots are written to ``<md_path stem>/`` beside it."""
    by_task = {r["task"]: r for r in results}
    plots = md_path.parent / md_path.stem
    text = "# Results\n\nGenerated by `cm-eval --all` (never edited by hand).\n\n"
    text += ("Sets as in the paper: near + on = T_near^on, far + off = T_far^off, "
             "near + off = T_near^off, far + on = T_far^on. Impulse is per control step; "
             "the paper's figures are from its appendix tables.\n\n" + LEGEND + "\n\n")
    motions = sorted({base_motion(t) for t in by_task} & set(by_task))
    for motion in motions:
        ours, p = by_task[motion], paper_motion(motion)
        kp, na = by_task.get(f"{motion}-Keypoint-Only"), by_task.get(f"{motion}-No-Aug")
        t = ours["trained"]
        text += (f"## {motion}\n\nCheckpoint `{Path(ours['checkpoint']).name}`: "
                 f"{plural(t['iterations'], 'PPO iteration')}, "
                 f"{t['num_envs']} envs on {t['device']}; "
                 f"{plural(ours['episodes'], 'episode')} per set"
                 + (f" (physics {ours['physics']})" if ours.get("physics") else "")
                 + "; key torque at "
                 f"`{ours.get('key_joint', '?')}`"
                 + (f" (the paper's: {p.key})" if p and p.key != "displacement" else "")
                 + f".\n\n{controllability_table(ours)}\n\n{shared_keypoints_note(ours)}")
        if p:
            text += f"The paper:\n\n{paper_table(p)}\n\n"
        text += f"### Contact control\n\n{on_off_table(ours, p)}\n\n"
        if kp is not None:
            text += ("### Keypoints alone (BeyondMimic's setting)\n\n"
                     f"{necessity_table(ours, kp, p)}\n\n"
                     f"{motion}-Keypoint-Only, all sets:\n\n{controllability_table(kp)}\n\n")
        if na is not None:
            paths = arrow_plots([ours, na], plots / motion)
            links = " ".join(f"![{q.stem}]({os.path.relpath(q, md_path.parent)})" for q in paths)
            text += (f"### Augmentation ablation\n\n{ablation_table(ours, na, p)}\n\n{links}\n\n"
                     f"{motion}-No-Aug, all sets:\n\n{controllability_table(na)}\n\n")
        text += _deploy_section(Path(ours["checkpoint"]))
        text += "### Against the paper's direction\n\n" + "".join(
            f"- {s}\n" for s in direction_findings(ours, p, kp, na)) + "\n"
    for task in sorted(t for t in by_task if base_motion(t) not in motions):
        r = by_task[task]  # a baseline whose motion was not evaluated
        text += f"## {task}\n\n{controllability_table(r)}\n\n"
    return text
