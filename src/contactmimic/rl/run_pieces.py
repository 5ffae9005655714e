"""A run's pieces: one entry per ``cm-train`` call that trained it (the first, then each
``--resume``), kept in ``run.json``'s ``pieces`` across resumes, and shown by
``tools/summarize_run.py`` and a shipped policy's ``curve.md``.

A piece says where it ran (``host``, ``run_dir``, ``resume``: the state it continued from),
on what (``card``, ``device``, ``num_envs``, ``physics``, ``world_size``), which code
(``commit``, how it was known in ``commit_from``, and ``source_digest``:
``utils/code_version.py``), and how far it got (``from_iteration``: iterations before it;
``iterations``: the run's count at its end; ``wall_time_s``; ``interrupted``: the signal
that stopped it, if one did). A run recorded before pieces were kept whole has them
rebuilt from what its ``run.json`` says (``earlier_pieces``).
"""

from __future__ import annotations

import datetime
import socket
from typing import Any

from contactmimic.utils.code_version import UNKNOWN, code_commit, source_digest
from contactmimic.utils.text import plural

Piece = dict[str, Any]

_LATEST_FIELDS = ("card", "device", "num_envs", "physics", "commit", "interrupted")
"""Fields a run.json keeps at its top level for its latest piece."""


def earlier_pieces(resumed: dict[str, Any]) -> list[Piece]:
    """The pieces of a resumed run's ``run.json``. A record written before every piece was
    kept (no ``pieces``: its one piece is the record itself; or pieces without their
    iterations or commit: the record's top level describes the last of them) is completed
    from its top-level fields."""
    pieces = [dict(p) for p in resumed.get("pieces") or []]
    if not pieces:
        pieces = [{"resume": resumed.get("resume"),
                   "world_size": int((resumed.get("distributed") or {}).get("world_size", 1)),
                   **({"from_iteration": 0} if not resumed.get("resume") else {})}]
    last = pieces[-1]
    for key in _LATEST_FIELDS:
        if key not in last and resumed.get(key) is not None:
            last[key] = resumed[key]
    if "iterations" not in last and resumed.get("iterations") is not None:
        last["iterations"] = int(resumed["iterations"])
    if "wall_time_s" not in last and len(pieces) == 1 and resumed.get("wall_time_s"):
        last["wall_time_s"] = resumed["wall_time_s"]  # the run's total is this piece's
    return pieces


def start_piece(record: dict[str, Any], resumed: dict[str, Any] | None, run_dir: str,
                world_size: int) -> list[Piece]:
    """The run's pieces with this one started (``record``: this call's run.json so far);
    the commit is looked for in the earlier pieces when git cannot tell it."""
    earlier = earlier_pieces(resumed) if resumed is not None else []
    commit, source = code_commit(earlier)
    piece: Piece = {
        "piece": len(earlier) + 1,
        "started": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "host": socket.gethostname(), "run_dir": run_dir, "resume": record.get("resume"),
        "card": record.get("card"), "device": record.get("device"),
        "num_envs": record.get("num_envs"), "physics": record.get("physics"),
        "world_size": world_size, "commit": commit, "commit_from": source,
        "source_digest": source_digest(),
        **({"task_options": record["task_options"]} if record.get("task_options") else {})}
    record["commit"] = commit
    return [*earlier, piece]


def begin_iterations(pieces: list[Piece], start: int) -> None:
    """This piece starts after ``start`` iterations (the resumed state's): an earlier piece
    that never wrote its count ended there."""
    pieces[-1]["from_iteration"] = start
    if len(pieces) > 1 and pieces[-2].get("iterations") is None:
        pieces[-2]["iterations"] = start
        pieces[-2]["iterations_from"] = "the resume state"


def end_piece(pieces: list[Piece], iterations: int | None, wall_time_s: float,
              interrupted: str | None) -> None:
    """The piece's end: the run's iteration count, its own wall time, the stopping signal."""
    last = pieces[-1]
    if iterations is not None:
        last["iterations"] = iterations
    last["wall_time_s"] = round(wall_time_s, 1)
    last["interrupted"] = interrupted


def join_earlier(pieces: list[Piece], earlier: dict[str, Any]) -> list[Piece]:
    """``pieces`` after those of the ``run.json`` record ``earlier``, for a run whose first
    piece resumed a state whose record did not travel with it (``tools/ship_policy.py
    --earlier-pieces``): renumbered, the first piece starting where they end. Refused where
    the run starts from scratch or ``earlier`` ends after the run's first piece begins."""
    from contactmimic.errors import ContactMimicError

    if not pieces or not pieces[0].get("resume"):
        raise ContactMimicError("the run's first piece starts from scratch: it has no earlier "
                                "pieces to join")
    before = earlier_pieces(earlier)
    end, start = before[-1].get("iterations"), pieces[0].get("from_iteration")
    if end is not None and start is not None and int(end) > int(start):
        raise ContactMimicError(f"the earlier pieces end at iteration {end}, after the run's "
                                f"first piece begins ({start}): not this run's past")
    joined = [dict(p) for p in (*before, *pieces)]
    if start is None and end is not None:
        joined[len(before)]["from_iteration"] = int(end)
    for i, p in enumerate(joined, 1):
        p["piece"] = i
    return joined


def resolve_commits(pieces: list[Piece]) -> list[Piece]:
    """The pieces with each ``unknown`` commit found, where this is a checkout, as the
    commit whose sources have the piece's ``source_digest`` (``commit_from``: ``digest``)."""
    from contactmimic.utils.code_version import commit_of_digest

    out = []
    for p in pieces:
        p = dict(p)
        if p.get("commit", UNKNOWN) == UNKNOWN and p.get("source_digest"):
            found = commit_of_digest(str(p["source_digest"]))
            if found:
                p["commit"], p["commit_from"] = found, "digest"
        out.append(p)
    return out


def _commit(p: Piece) -> str:
    commit = p.get("commit") or UNKNOWN
    return "?" if commit == UNKNOWN else str(commit)


def pieces_table(pieces: list[Piece]) -> str:
    """Markdown: one row per piece (an empty string for none)."""
    if not pieces:
        return ""
    rows = ["| piece | iterations | where | card | worlds | commit | wall time | ended |",
            "|---|---|---|---|---|---|---|---|"]
    for i, p in enumerate(pieces, 1):
        start, end = p.get("from_iteration"), p.get("iterations")
        span = f"{'?' if start is None else start} -> {'?' if end is None else end}"
        where = p.get("host") or (f"from `{p['resume']}`" if p.get("resume") else "?")
        card = p.get("card") or p.get("device") or "?"
        if (p.get("world_size") or 1) > 1:
            card = f"{p['world_size']} x {card}"
        wall = f"{p['wall_time_s'] / 60:.1f} min" if p.get("wall_time_s") else "?"
        ended = f"stopped by {p['interrupted']}" if p.get("interrupted") else (
            "ran to the end" if p.get("wall_time_s") else "?")
        rows.append(f"| {p.get('piece', i)} | {span} | {where} | {card} | "
                    f"{p.get('num_envs', '?')} | {_commit(p)} | {wall} | {ended} |")
    return "\n".join(rows)


def pieces_section(pieces: list[Piece]) -> str:
    """The pieces as a section of a run's curve (``curve.md``, ``tools/summarize_run.py``);
    empty for none."""
    if not pieces:
        return ""
    first = pieces[0].get("resume")
    lost = (f"\nThe first piece continued from `{first}`; the pieces before it were not "
            "recorded (their run.json did not travel with that state; "
            "`tools/ship_policy.py --earlier-pieces RUN_JSON` joins them).\n" if first else "")
    return (f"\n## Pieces\n\nTrained in {plural(len(pieces), 'piece')} (`cm-train`, then "
            "each `--resume`; iterations: the run's count before and after each; commit: "
            "the code's, `?` where neither git nor a later checkout could tell it):\n\n"
            + pieces_table(pieces) + "\n" + lost + "\n")
