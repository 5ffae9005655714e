"""A run's pieces (``rl/run_pieces.py``): every ``cm-train`` call of a run is kept in its
``run.json`` across resumes, with where it ran, its card, its iterations and its commit,
also where the tree has no git history (``utils/code_version.py``), and shipped in the
policy's ``run.json`` and ``curve.md``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from contactmimic.errors import ContactMimicError
from contactmimic.rl.run_pieces import (
    begin_iterations,
    earlier_pieces,
    join_earlier,
    pieces_section,
    resolve_commits,
)
from contactmimic.utils.code_version import (
    UNKNOWN,
    code_commit,
    commit_digest,
    git_commit,
    source_digest,
)

REPO = Path(__file__).resolve().parents[1]
NO_GIT = {"GIT_DIR": "/nonexistent/.git"}
"""An environment in which git finds no repository: a tree copied without its history."""

FIRST_PIECE = {"task": "Sit-And-Squat", "commit": "e854112", "card": "NVIDIA H100 80GB HBM3",
               "num_envs": 4096, "device": "cuda:0", "resume": None, "physics": "mujoco-warp",
               "wall_time_s": 954.3, "interrupted": "SIGTERM", "iterations": 1217}
"""policies/Sit-And-Squat/run.json as written before every piece was kept (no pieces)."""


def test_a_record_without_pieces_is_its_one_piece() -> None:
    (piece,) = earlier_pieces(FIRST_PIECE)
    assert piece["from_iteration"] == 0 and piece["iterations"] == 1217
    assert piece["commit"] == "e854112" and piece["card"] == "NVIDIA H100 80GB HBM3"
    assert piece["wall_time_s"] == 954.3 and piece["interrupted"] == "SIGTERM"
    assert "| 1 | 0 -> 1217 |" in pieces_section([piece])


def test_a_piece_that_never_wrote_its_end_ends_where_the_next_begins() -> None:
    """../shared/runs/Sit-And-Squat/run.json: its one piece (a resume) was stopped before it
    wrote its iterations; the piece resumed from its resume.pt tells where it ended."""
    cut = {"task": "Sit-And-Squat", "commit": "unknown", "card": "NVIDIA H100 80GB HBM3",
           "resume": "/runs/relay/resume.pt",
           "pieces": [{"resume": "/runs/relay/resume.pt", "device": "cuda:0",
                       "num_envs": 4096, "physics": "mujoco-warp", "world_size": 1}]}
    pieces = [*earlier_pieces(cut), {"piece": 2}]
    begin_iterations(pieces, 1901)
    assert pieces[0]["iterations"] == 1901 and pieces[1]["from_iteration"] == 1901
    assert pieces[0]["card"] == "NVIDIA H100 80GB HBM3"
    section = pieces_section(pieces)
    assert "| 1 | ? -> 1901 |" in section and "| ? |" in section  # commit unknown
    assert "pieces before it were not recorded" in section
    # the record that did not travel (policies/Sit-And-Squat/run.json) joined at shipping
    joined = join_earlier(pieces, FIRST_PIECE)
    assert [(p["piece"], p.get("from_iteration"), p.get("iterations")) for p in joined] == [
        (1, 0, 1217), (2, 1217, 1901), (3, 1901, None)]
    assert "not recorded" not in pieces_section(joined)
    with pytest.raises(ContactMimicError, match="not this run's past"):
        join_earlier(joined[1:], {**FIRST_PIECE, "iterations": 2000})
    with pytest.raises(ContactMimicError, match="from scratch"):
        join_earlier(earlier_pieces(FIRST_PIECE), FIRST_PIECE)


def test_the_commit_is_known_without_git(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a git checkout the commit comes from CONTACTMIMIC_COMMIT, else from an earlier
    piece that ran the same sources; a checkout later finds the commit of a piece's digest."""
    head = git_commit()
    assert head, "the tests run in a git checkout"
    for key, value in NO_GIT.items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("CONTACTMIMIC_COMMIT", raising=False)
    assert git_commit() is None
    assert code_commit() == (UNKNOWN, "none")
    same = {"commit": head, "source_digest": source_digest()}
    other = {"commit": "0123abc", "source_digest": "not these sources"}
    assert code_commit([other, same]) == (head, "pieces")
    assert code_commit([other]) == (UNKNOWN, "none")
    monkeypatch.setenv("CONTACTMIMIC_COMMIT", "feed123")
    assert code_commit() == ("feed123", "CONTACTMIMIC_COMMIT")
    monkeypatch.delenv("GIT_DIR")
    lost = {"commit": UNKNOWN, "source_digest": commit_digest("HEAD~1")}
    nowhere = {"commit": UNKNOWN, "source_digest": "0" * 16}
    found, not_found = resolve_commits([lost, nowhere])
    assert found["commit_from"] == "digest"  # the newest commit with those sources
    assert commit_digest(found["commit"]) == lost["source_digest"]
    assert not_found["commit"] == UNKNOWN


def train(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    full.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    proc = subprocess.run([sys.executable, "-m", "contactmimic.cli.train", "--device", "cpu",
                           *args], cwd=REPO, env=full, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc


def test_pieces_survive_two_resumes(tmp_path: Path) -> None:
    """1 iteration, resumed for one more, resumed again for one more without git: three
    pieces with their iterations and commit, in run.json and in the shipped curve.md."""
    train("--task", "Track-Stand-Squat", "--num-envs", "2", "--max-iterations", "1",
          "--log-dir", str(tmp_path))
    (run_dir,) = (tmp_path / "track_stand_squat").iterdir()
    train("--resume", str(run_dir / "resume.pt"), "--max-iterations", "2")
    env = {**NO_GIT, "CONTACTMIMIC_COMMIT": ""}
    train("--resume", str(run_dir / "resume.pt"), "--max-iterations", "3", env=env)
    run = json.loads((run_dir / "run.json").read_text())
    pieces = run["pieces"]
    head = git_commit()
    assert [(p["from_iteration"], p["iterations"]) for p in pieces] == [(0, 1), (1, 2), (2, 3)]
    assert [p["commit"] for p in pieces] == [head] * 3 and run["commit"] == head
    assert [p["commit_from"] for p in pieces] == ["git", "git", "pieces"]
    assert [p["piece"] for p in pieces] == [1, 2, 3]
    assert all(p["card"] == "cpu" and p["num_envs"] == 2 and p["host"] for p in pieces)
    assert pieces[0]["resume"] is None and pieces[2]["resume"] == str(run_dir / "resume.pt")

    from contactmimic.rl.ship import ship_run

    out, shipped = ship_run(run_dir, out=tmp_path / "shipped")
    assert [p["iterations"] for p in shipped["pieces"]] == [1, 2, 3]
    assert json.loads((out / "run.json").read_text())["pieces"] == shipped["pieces"]
    curve = (out / "curve.md").read_text()
    for row in (f"| 1 | 0 -> 1 | {pieces[0]['host']} | cpu | 2 | {head} |",
                f"| 2 | 1 -> 2 | {pieces[1]['host']} | cpu | 2 | {head} |",
                f"| 3 | 2 -> 3 | {pieces[2]['host']} | cpu | 2 | {head} |"):
        assert row in curve, curve
