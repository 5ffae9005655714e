"""results.json, the Markdown tables and the arrow plots (paper Fig. 4 style)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SET_LABELS = {"near_on": "near + on", "far_off": "far + off", "near_off": "near + off",
              "far_on": "far + on"}
COLUMNS = [("contact_bodies", "contact bodies"), ("contact_impulse_Ns", "impulse per step (N s)"),
           ("key_joint_torque_Nm", "key torque (N m)"),
           ("episode_impulse_Ns", "episode impulse (N s)"), ("mpjpe_cm", "MPJPE (cm)"),
           ("object_displacement_m", "obj. disp. (m)"), ("failure_rate", "failure")]
"""The table's columns; the first three also get arrow plots. The impulse per step is the
paper's figure, the episode impulse its sum over the episode."""


def fmt(v: dict[str, float]) -> str:
    if v["mean"] != v["mean"]:  # nan
        return "-"
    return f"{v['mean']:.2f} ± {v['std']:.2f}"


def controllability_table(result: dict[str, Any]) -> str:
    """Rows: the four trajectory sets; columns: the metrics (contact bodies with Ref)."""
    ref = result["ref_contact_bodies"]
    head = "| set | " + " | ".join(c[1] for c in COLUMNS) + " |"
    rows = [head, "|---" * (len(COLUMNS) + 1) + "|"]
    for s, label in SET_LABELS.items():
        m = result["sets"][s]
        cells = [fmt(m[k]) for k, _ in COLUMNS]
        cells[0] += f" (Ref {ref[s]:.2f})"
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def comparison_table(results: list[dict[str, Any]], sets: tuple[str, ...]) -> str:
    keys = [("contact_bodies", "contact bodies"), ("contact_impulse_Ns", "impulse per step (N s)"),
            ("object_displacement_m", "obj. disp. (m)"), ("mpjpe_cm", "MPJPE (cm)")]
    head = "| run | set | " + " | ".join(k[1] for k in keys) + " |"
    rows = [head, "|---" * (len(keys) + 2) + "|"]
    for r in results:
        for s in sets:
            rows.append(f"| {r['task']} | {SET_LABELS[s]} | "
                        + " | ".join(fmt(r["sets"][s][k]) for k, _ in keys) + " |")
    return "\n".join(rows)


def write_outputs(result: dict[str, Any], out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(result, indent=2))
    md = out / "results.md"
    physics = f", physics {result['physics']}" if result.get("physics") else ""
    md.write_text(f"# {result['task']} ({result['episodes']} episodes per set{physics}, "
                  f"checkpoint `{result['checkpoint']}`)\n\n{controllability_table(result)}\n")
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
