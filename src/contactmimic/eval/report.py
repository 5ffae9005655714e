"""results.json, the Markdown tables and the arrow plots (paper Fig. 4 style)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from contactmimic.utils.text import plural

SET_LABELS = {"near_on": "near + on", "far_off": "far + off", "near_off": "near + off",
              "far_on": "far + on"}
COLUMNS = [("contact_bodies", "contact bodies"), ("contact_impulse_Ns", "impulse per step (N s)"),
           ("key_joint_torque_Nm", "key torque (N m)"),
           ("episode_impulse_Ns", "episode impulse (N s)"), ("mpjpe_cm", "MPJPE (cm)"),
           ("object_displacement_m", "obj. disp. (m)"), ("failure_rate", "failure")]
"""The table's columns; the first three also get arrow plots. The impulse per step is the
paper's figure, the episode impulse its sum over the episode."""


LEGEND = (
    "Sets: near / far = the clip's keypoints / those of its far (inflated-geometry) variant; "
    "on / off = the task's contact labels commanded on / off. Ref = bodies touching the "
    "target part in the clip's own labels (what exact tracking reaches; 0 for far keypoints). "
    "n = episodes per set; a cell is the mean ± the standard deviation over them (the one "
    "value when n = 1). Key torque: the mean signed torque at the named joint.")
"""What the tables' labels mean, printed and written under them."""


def fmt(v: dict[str, float], n: int | None = None) -> str:
    """``mean ± std``; the mean alone for one episode (``n`` = 1), '-' for none."""
    if v["mean"] != v["mean"]:  # nan
        return "-"
    if n == 1:
        return f"{v['mean']:.2f}"
    return f"{v['mean']:.2f} ± {v['std']:.2f}"


def _label(result: dict[str, Any], key: str, label: str) -> str:
    if key == "key_joint_torque_Nm" and result.get("key_joint"):
        return f"key torque (N m, {result['key_joint']})"
    return label


def controllability_table(result: dict[str, Any]) -> str:
    """Rows: the four trajectory sets; columns: n, the metrics, and Ref beside the contact
    bodies (``LEGEND`` says what each means)."""
    ref, n = result["ref_contact_bodies"], result.get("episodes")
    labels = [_label(result, k, lab) for k, lab in COLUMNS]
    labels.insert(1, "Ref")
    head = "| set | n | " + " | ".join(labels) + " |"
    rows = [head, "|---" * (len(labels) + 2) + "|"]
    for s, label in SET_LABELS.items():
        m = result["sets"][s]
        cells = [fmt(m[k], n) for k, _ in COLUMNS]
        cells.insert(1, f"{ref[s]:.2f}")
        rows.append(f"| {label} | {n if n is not None else '?'} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def comparison_table(results: list[dict[str, Any]], sets: tuple[str, ...]) -> str:
    keys = [("contact_bodies", "contact bodies"), ("contact_impulse_Ns", "impulse per step (N s)"),
            ("object_displacement_m", "obj. disp. (m)"), ("mpjpe_cm", "MPJPE (cm)")]
    head = "| run | set | n | " + " | ".join(k[1] for k in keys) + " |"
    rows = [head, "|---" * (len(keys) + 3) + "|"]
    for r in results:
        n = r.get("episodes")
        for s in sets:
            rows.append(f"| {r['task']} | {SET_LABELS[s]} | {n if n is not None else '?'} | "
                        + " | ".join(fmt(r["sets"][s][k], n) for k, _ in keys) + " |")
    return "\n".join(rows)


def result_header(result: dict[str, Any]) -> str:
    """The line above a result's table (printed by cm-eval and heading its results.md): the
    task, the episodes per set, the step cap each episode ran under, the physics and the
    checkpoint."""
    cap = result.get("max_steps")
    steps = "each the whole clip" if cap is None else f"each at most {plural(int(cap), 'step')}"
    physics = f", physics {result['physics']}" if result.get("physics") else ""
    return (f"# {result['task']} ({plural(result['episodes'], 'episode')} per set, {steps}"
            f"{physics}, checkpoint `{result['checkpoint']}`)")


def write_outputs(result: dict[str, Any], out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(result, indent=2))
    md = out / "results.md"
    md.write_text(f"{result_header(result)}\n\n{controllability_table(result)}\n\n{LEGEND}\n")
    return [out / "results.json", md, *arrow_plots([result], out)]


def arrow_plots(results: list[dict[str, Any]], out: Path) -> list[Path]:
    """One PNG per metric: arrows near on -> near off and far on -> far off per run (solid
    for the first run, dotted for the others, as the paper's ablation figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, label in COLUMNS[:3]:
        fig, ax = plt.subplots(figsize=(5.0, 3.6))
        for i, r in enumerate(results):
            for x, (a, b) in enumerate((("near_on", "near_off"), ("far_on", "far_off"))):
                ya, yb = r["sets"][a][key]["mean"], r["sets"][b][key]["mean"]
                xx = x + 0.15 * i
                ax.annotate("", xy=(xx, yb), xytext=(xx, ya),
                            arrowprops={"arrowstyle": "->", "lw": 2,
                                        "ls": "-" if i == 0 else ":",
                                        "color": f"C{i}"})
                ax.plot([xx], [ya], "o", color=f"C{i}",
                        label=f"{r['task']} (o: on, x: off)" if x == 0 else None)
                ax.plot([xx], [yb], "x", color=f"C{i}")  # keeps the arrow head in view
        ax.set_xticks([0, 1], ["near: on → off", "far: on → off"])
        ax.set_xlim(-0.5, 1.5 + 0.15 * (len(results) - 1))
        ax.set_ylabel(label)
        ax.set_title(f"{label}: label on → off")
        ax.legend(fontsize=7)
        ax.margins(y=0.2)
        fig.tight_layout()
        path = out / f"arrows_{key}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
