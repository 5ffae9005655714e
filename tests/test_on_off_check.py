"""``cm-train --eval-interval``: the on/off contact check inside training (CPU, the real
simulator, 2 training worlds, 2 worlds per set, 8 steps per check)."""

from __future__ import annotations

import json
import math
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
import torch
from test_cli import one_error_line, run, sigterm_after_first_iteration

from contactmimic.eval.metrics import Rollout
from contactmimic.eval.rollout import episodes_of, set_worlds, start_sets
from contactmimic.eval.training_curve import load_scalars, on_off_table, run_on_off_section
from contactmimic.rl.on_off_check import on_off_ratio

CHECK = ("--eval-interval", "1", "--eval-worlds", "2", "--eval-steps", "8")
METRICS = ("contact_bodies", "contact_impulse_Ns", "failure_rate", "mpjpe_cm", "low_root_offset_cm")


def sit_and_squat_run(log_dir: Path, *extra: str) -> Path:
    """The run folder of 2 iterations of Sit-And-Squat on 2 CPU worlds, seed 0."""
    proc = run("contactmimic.cli.train", "--task", "Sit-And-Squat", "--num-envs", "2",
               "--max-iterations", "2", "--device", "cpu", "--seed", "0", "--log-dir",
               str(log_dir), *extra)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (run_json,) = log_dir.rglob("run.json")
    return run_json.parent


@pytest.fixture(scope="module")
def checked_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return sit_and_squat_run(tmp_path_factory.mktemp("checked"), *CHECK)


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return sit_and_squat_run(tmp_path_factory.mktemp("plain"))


def test_check_writes_entries_and_tensorboard_tags(checked_run: Path, tmp_path: Path
                                                    ) -> None:
    meta = json.loads((checked_run / "run.json").read_text())
    assert meta["on_off_check"] == {"interval": 1, "worlds_per_set": 2, "max_steps": 8}
    checks = meta["on_off_checks"]
    assert [c["iteration"] for c in checks] == [0, 1]
    for c in checks:
        assert c["wall_s"] > 0.0 and c["worlds_per_set"] == 2 and c["steps"] == 8
        assert c["steps_run"] == 8  # no world fell in 8 steps: no early end
        for name in ("near_on", "near_off"):
            assert set(c[name]) == set(METRICS)
            assert 0.0 <= c[name]["failure_rate"] <= 1.0 and c[name]["mpjpe_cm"] > 0.0
        assert set(c["on_off_ratio"]) == {"contact_bodies", "contact_impulse_Ns"}
    scalars = load_scalars(checked_run)
    for name in ("near_on", "near_off"):
        for metric in METRICS:
            assert [s for s, _ in scalars[f"OnOffCheck/{name}/{metric}"]] == [0, 1]
    assert [s for s, _ in scalars["OnOffCheck/on_off_ratio/contact_impulse_Ns"]] == [0, 1]
    assert [s for s, _ in scalars["OnOffCheck/wall_s"]] == [0, 1]
    mpjpe = dict(scalars["OnOffCheck/near_on/mpjpe_cm"])[1]
    assert mpjpe == pytest.approx(checks[1]["near_on"]["mpjpe_cm"], abs=1e-3)
    section = run_on_off_section(checked_run)
    rows = section.split("| iteration |")[1].splitlines()[2:]
    assert [r.split(" | ")[0] for r in rows] == ["| 0", "| 1"]
    from contactmimic.rl.ship import write_curve

    curve = tmp_path / "curve.md"  # a shipped policy's, up to its checkpoint
    write_curve(checked_run, curve, {**meta, "checkpoint": "model_0.pt", "iterations": 1})
    text = curve.read_text()
    assert "## On/off contact check" in text
    assert [r.split(" | ")[0] for r in text.split("contact bodies on")[1].splitlines()[2:]] \
        == ["| 0"]


def test_check_leaves_training_untouched(checked_run: Path, plain_run: Path) -> None:
    """Same seed, with and without the check: the networks after 2 iterations (weights
    and the observation normaliser's statistics) are bit-identical."""
    with_check = torch.load(checked_run / "model_1.pt", weights_only=False)
    without = torch.load(plain_run / "model_1.pt", weights_only=False)
    for net in ("actor_state_dict", "critic_state_dict"):
        assert with_check[net].keys() == without[net].keys()
        for key, value in without[net].items():
            assert torch.equal(with_check[net][key], value), (net, key)
    assert "obs_normalizer._mean" in without["actor_state_dict"]
    assert int(without["actor_state_dict"]["obs_normalizer.count"]) > 0
    assert "on_off_checks" not in json.loads((plain_run / "run.json").read_text())


def test_resume_keeps_the_checks_and_a_stop_checks_its_last_iteration(
        checked_run: Path, tmp_path: Path) -> None:
    """A resumed piece goes on with the run's check settings and appends to its entries;
    stopped by SIGTERM, it checks the saved iteration after saving it (iteration 2 is not
    due at interval 100)."""
    moved = tmp_path / "moved_run"
    shutil.copytree(checked_run, moved)
    returncode, out, err = sigterm_after_first_iteration(
        ["--resume", str(moved / "resume.pt"), "--max-iterations", "50", "--device", "cpu",
         "--eval-interval", "100"], timeout=600)
    assert returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    lines = out.strip().splitlines()
    assert lines[-2].startswith("on/off check it 3: contact bodies")
    assert lines[-1].startswith(f"SIGTERM: saved {moved / 'model_2.pt'}")
    meta = json.loads((moved / "run.json").read_text())
    assert meta["interrupted"] == "SIGTERM"
    assert meta["on_off_check"] == {"interval": 100, "worlds_per_set": 2, "max_steps": 8}
    checks = meta["on_off_checks"]
    assert [c["iteration"] for c in checks] == [0, 1, 2]
    earlier = json.loads((checked_run / "run.json").read_text())["on_off_checks"]
    assert checks[:2] == earlier
    assert checks[2]["worlds_per_set"] == 2 and checks[2]["steps"] == 8
    steps = [s for s, _ in load_scalars(moved)["OnOffCheck/near_off/contact_bodies"]]
    assert steps == [0, 1, 2]


def test_tracking_task_is_one_error_line(tmp_path: Path) -> None:
    line = one_error_line(run("contactmimic.cli.train", "--task", "Track-Stand-Squat",
                              "--eval-interval", "10", "--device", "cpu", "--log-dir",
                              str(tmp_path / "logs"), cwd=tmp_path, timeout=300))
    assert "--eval-interval needs a contact task" in line
    assert "Track-Stand-Squat has no contact command" in line
    line = one_error_line(run("contactmimic.cli.train", "--task", "Sit-And-Squat",
                              "--eval-worlds", "4", "--device", "cpu", "--log-dir",
                              str(tmp_path / "logs"), cwd=tmp_path, timeout=300))
    assert "add --eval-interval N" in line
    assert not (tmp_path / "logs").exists()


def test_ratio_has_a_floor_under_the_label_off() -> None:
    assert on_off_ratio(1.5, 0.5, 0.1) == 3.0
    assert on_off_ratio(1.5, 0.0, 0.1) == pytest.approx(15.0)  # off never touches
    assert on_off_ratio(0.0, 0.0, 0.1) == 0.0
    assert math.isnan(on_off_ratio(math.nan, 0.2, 0.1))


def test_curve_table_of_checks() -> None:
    scalars = {"OnOffCheck/near_on/contact_bodies": [(0, 0.5), (10, 1.25)],
               "OnOffCheck/near_off/contact_bodies": [(0, 0.5), (10, 0.25)],
               "OnOffCheck/on_off_ratio/contact_bodies": [(0, 1.0), (10, 5.0)],
               "Train/mean_reward": [(0, 1.0)]}
    table = on_off_table(scalars)
    assert table is not None
    rows = table.splitlines()
    assert rows[0].startswith("| iteration | contact bodies on | off | on/off | impulse on")
    assert rows[3].startswith("| 10 | 1.25 | 0.25 | 5.00 | - |")
    assert on_off_table({"Train/mean_reward": [(0, 1.0)]}) is None


def test_both_sets_share_one_env_half_each() -> None:
    """near_on on the first half of the worlds, near_off (the label flipped) on the other,
    all at frame 0 of the near keypoints; a rollout splits back by those blocks."""
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.registry import get_task
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand

    assert set_worlds(4, ("near_on", "near_off")) == {"near_on": slice(0, 2),
                                                       "near_off": slice(2, 4)}
    cfg = get_task("Sit-And-Squat").env_cfg()
    env = ManagerBasedRLEnv(cfg, num_envs=4, device="cpu")
    try:
        start_sets(env, ("near_on", "near_off"))
        cmd = env.command_manager.term_of("motion", ContactMotionCommand)
        assert cmd.flip.tolist() == [False, False, True, True]
        assert cmd.clip_index.tolist() == [0, 0, 0, 0]
        assert cmd.frame.tolist() == [0, 0, 0, 0]
    finally:
        env.close()
    steps, worlds = 3, 4
    r = Rollout(dt=0.02, alive=np.ones((steps, worlds), bool),
                failed=np.array([False, True, False, True]),
                force=np.arange(steps * worlds, dtype=float).reshape(steps, worlds, 1, 1),
                target_parts=(0,), body_pos=np.zeros((steps, worlds, 2, 3)),
                ref_body_pos=np.zeros((steps, worlds, 2, 3)), pelvis_index=0,
                key_torque=np.zeros((steps, worlds)))
    off = episodes_of(r, slice(2, 4))
    assert off.failed.tolist() == [False, True] and off.alive.shape == (steps, 2)
    assert off.force[:, :, 0, 0].tolist() == [[2.0, 3.0], [6.0, 7.0], [10.0, 11.0]]
    assert off.object_pos is None


def test_low_root_offset_by_hand() -> None:
    """The root's height above the reference over the steps where the reference root is
    within 5 cm of its lowest, the other steps and the dead ones left out."""
    from contactmimic.eval.metrics import Rollout, low_root_offset_cm

    t, e = 4, 2
    ref = np.zeros((t, e, 1, 3))
    ref[:, :, 0, 2] = np.array([0.8, 0.52, 0.50, 0.70])[:, None]  # steps 1 and 2 are low
    body = ref.copy()
    body[:, 0, 0, 2] += np.array([0.3, 0.01, 0.03, 0.3])  # episode 0: +1 and +3 cm there
    body[:, 1, 0, 2] -= 0.02  # episode 1: 2 cm below, but its step 2 is not alive
    alive = np.ones((t, e), dtype=bool)
    alive[2, 1] = False
    r = Rollout(dt=0.02, alive=alive, failed=np.zeros(e, dtype=bool),
                force=np.zeros((t, e, 1, 1)), target_parts=(0,), body_pos=body,
                ref_body_pos=ref, pelvis_index=0, key_torque=np.zeros((t, e)))
    assert low_root_offset_cm(r) == pytest.approx([2.0, -2.0])
