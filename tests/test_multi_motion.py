"""One policy for several motions (Contact-Multi,
``tasks/contact/mdp/multi_motion_command.py``): the scene layout, label mixing groups,
per-motion statistics, and on the real simulator the per-world motion draw, packed clips,
parking and a two-clip run that trains, resumes and evaluates."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import torch
from test_cli import one_error_line, run

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import load_clip
from contactmimic.objects.serialize import scene_objects_from_metadata
from contactmimic.tasks.contact.mdp.motion_set import layout_motion_set
from contactmimic.tasks.contact.mdp.motion_stats import MotionStats
from contactmimic.tasks.contact.mdp.multi_motion_cfg import parse_mix_groups

CLIPS = ("data/humoto_clips/sit_and_squat.npz", "data/humoto_clips/lean_backrest_i.npz")
REPO = Path(__file__).resolve().parents[1]


def _objects(stem: str) -> tuple:
    return scene_objects_from_metadata(load_clip(REPO / f"data/humoto_clips/{stem}.npz").metadata)


def test_layout_shares_an_object_and_numbers_different_ones() -> None:
    chair = _objects("sit_and_squat")[0]
    moved = dataclasses.replace(chair, pos=(1.0, 2.0, 0.0))
    other = _objects("lean_backrest_i")[0]
    layout = layout_motion_set([[chair], [moved], [other]], ["a", "b", "c"])
    assert [e.name for e in layout.entities] == ["chair", "chair_2"]
    assert layout.entity_of == ((0,), (0,), (1,))  # a and b share one entity
    assert layout.columns == ((0, 1, 2), (0, 1, 2), (3, 4, 5))
    assert layout.poses[1][0][:3] == (1.0, 2.0, 0.0)
    assert layout.active(2) == (False, True)


def test_mix_groups_are_pairs_of_known_motions() -> None:
    assert parse_mix_groups(["b:a"], ["a", "b", "c"]) == [(1, 0)]
    for bad in (["a"], ["a:a"], ["a:x"], ["a:b", "b:c"]):
        with pytest.raises(ContactMimicError):
            parse_mix_groups(bad, ["a", "b", "c"])


def test_motion_stats_match_counts_by_hand() -> None:
    stats = MotionStats(("a", "b"), num_envs=4, step_dt=0.02, device="cpu")
    motion = torch.tensor([0, 0, 1, 1])
    stats.count_step(motion, [torch.tensor([1.0, 3.0, 5.0, 7.0]), torch.zeros(4)])
    stats.count_step(motion, [torch.tensor([3.0, 1.0, 5.0, 7.0]), torch.ones(4)])
    stats.count_episodes(motion, ended=torch.tensor([True, True, True, False]),
                         failed=torch.tensor([True, False, False, False]),
                         length_steps=torch.tensor([10, 30, 50, 99]))
    stats.count_starts(motion, torch.tensor([True, True, False, True]))
    logs = stats.window_logs()
    assert logs["Motion/a/success_rate"] == pytest.approx(0.5)
    assert logs["Motion/a/episode_length_s"] == pytest.approx(0.4)  # (10 + 30) / 2 * 0.02
    assert logs["Motion/a/error_body_pos"] == pytest.approx(2.0)
    assert logs["Motion/b/error_body_pos"] == pytest.approx(6.0)
    assert logs["Motion/b/error_joint_pos"] == pytest.approx(0.5)
    assert logs["Motion/b/success_rate"] == pytest.approx(1.0)  # 99 steps not ended
    assert logs["Motion/b/episode_length_s"] == pytest.approx(1.0)
    assert logs["Motion/a/episodes"] == 2 and logs["Motion/b/episodes"] == 1
    assert stats.window_logs()["Motion/a/success_rate"] == pytest.approx(0.5)  # repeated


@pytest.fixture(scope="module")
def multi_env():
    from contactmimic.registry import get_task

    spec = get_task("Contact-Multi")
    cfg = spec.env_cfg(clips=list(CLIPS), mix_contact_groups=["Sit-And-Squat:Lean-Backrest-I"],
                       mix_contact_prob=0.5)
    env = spec.make_env(cfg, num_envs=16, device="cpu")
    yield env
    env.close()


def test_every_motion_is_drawn_from_its_packed_clip(multi_env) -> None:
    cmd = multi_env.command_manager.get_term("motion")
    lengths = [c.num_frames for c in cmd.clips]
    assert cmd.clip_offset.tolist() == [0, lengths[0], sum(lengths[:2]), sum(lengths[:3]),
                                        sum(lengths[:4])]
    assert cmd.ref_joint_pos.shape[0] == sum(lengths)  # packed: no padding
    seen = set()
    for _ in range(4):
        multi_env.reset()
        seen |= set(cmd.motion.tolist())
        assert torch.equal(cmd.frame, cmd.clip_offset[cmd.clip_index] + cmd.time_steps)
        near = cmd.near_clips[cmd.motion]
        assert bool(((cmd.clip_index >= near) & (cmd.clip_index <= near + cmd.num_far[cmd.motion])
                     ).all())  # each world follows a clip of its own motion
        assert bool((cmd.time_steps < cmd.clip_length[cmd.clip_index] - 1).all())
    assert seen == {0, 1}


def test_parked_objects_never_touch_the_robot(multi_env) -> None:
    cmd = multi_env.command_manager.get_term("motion")
    multi_env.reset()
    full = cmd.contacts.scene  # the scene's columns of every entity
    actions = torch.zeros(multi_env.num_envs, multi_env.action_manager.total_dim)
    for _ in range(25):
        multi_env.step(actions)
        force = full.force()  # (N, B, all parts)
        for e, view in enumerate(cmd.entities):
            parked = ~cmd.entity_active[cmd.motion, e] | cmd.removed
            cols = [i for i, name in enumerate(full.entity_of_part) if name == view.name]
            assert float(force[parked][..., cols].abs().sum()) == 0.0
            far = (view.pos_w - multi_env.robot.body_pos_w(cmd.anchor_id)).norm(dim=-1)
            assert bool((far[parked] > 5.0).all())
    # the world's own columns: its motion's labels and contacts have one motion's width
    assert cmd.target_labels.shape[-1] == cmd.contacts.force().shape[-1] == 3


def test_mixed_episodes_get_the_partner_labels(multi_env) -> None:
    cmd = multi_env.command_manager.get_term("motion")
    for _ in range(3):
        multi_env.reset()
        if bool(cmd.mixed.any()):
            break
    assert bool(cmd.mixed.any())
    assert torch.equal(cmd.label_motion[cmd.mixed], 1 - cmd.motion[cmd.mixed])
    assert torch.equal(cmd.label_motion[~cmd.mixed], cmd.motion[~cmd.mixed])
    logs = cmd.window_logs()
    assert float(logs["Mix/mixed"]) > 0


def test_focus_motion_names_the_motions(multi_env) -> None:
    cmd = multi_env.command_manager.get_term("motion")
    with pytest.raises(ContactMimicError, match="Lean-Backrest-I"):
        cmd.focus_motion("Sit")
    cmd.focus_motion("Lean-Backrest-I")
    multi_env.reset()
    assert set(cmd.motion.tolist()) == {1}
    assert cmd.num_frames == cmd.clips[cmd.packed.near_clip[1]].num_frames
    cmd.focus_motion(None)


def test_the_task_names_the_motions_its_command_plays(multi_env) -> None:
    """``TaskSpec.motions`` (what cm-play checks --motion against before the simulator)
    agrees with the built command."""
    from contactmimic.registry import get_task

    names = multi_env.command_manager.get_term("motion").motion_names
    assert list(get_task("Contact-Multi").motions(clips=list(CLIPS))) == list(names)


def test_resume_restores_the_bins_and_the_motion_weights(multi_env, tmp_path: Path) -> None:
    """A motion set's checkpoint keeps the failure counts per bin of each motion and the
    failure rate per motion that weighs the motion draw; loading it puts both back."""
    from contactmimic.registry import get_task
    from contactmimic.rl.runner import RESUME_FILE, ContactMimicRunner

    cmd = multi_env.command_manager.get_term("motion")
    before = {k: v.clone() for k, v in cmd.sampling_state().items()}
    assert set(before) == {"bin_failed_count", "motion_failure"}
    cfg = get_task("Contact-Multi").runner_cfg().to_rsl_rl()
    try:
        bins, weights = torch.rand_like(cmd.bin_failed_count), torch.tensor([0.7, 0.1])
        cmd.bin_failed_count.copy_(bins)
        cmd.motion_failure.copy_(weights)
        ContactMimicRunner(multi_env, cfg, log_dir=str(tmp_path)).save(
            str(tmp_path / "model_0.pt"))
        cmd.bin_failed_count.zero_()
        cmd.motion_failure.zero_()
        ContactMimicRunner(multi_env, cfg).load(str(tmp_path / RESUME_FILE))
        assert torch.equal(cmd.bin_failed_count, bins)
        assert torch.equal(cmd.motion_failure, weights)
    finally:
        for k, v in before.items():
            cmd.sampling_state()[k].copy_(v)


def test_the_training_mix_adds_the_resumed_runs_episodes(multi_env) -> None:
    """run.json's ``training_mix``: the kinds of episode started (``mixed`` among them),
    counted over the resumed run's pieces too."""
    cmd = multi_env.command_manager.get_term("motion")
    started = dict(zip(cmd.episode_kind_names, cmd.episodes_started.tolist(), strict=True))
    earlier = {"training_mix": {"episodes_started": {"mixed": 5, "near_on": 2}}}
    mix = multi_env.command_manager.run_record(earlier)["training_mix"]
    assert mix["episodes_started"]["mixed"] == int(started["mixed"]) + 5
    assert mix["episodes_started"]["near_on"] == int(started["near_on"]) + 2
    assert sum(mix["started"].values()) == pytest.approx(1.0, abs=1e-3)
    assert set(mix["configured"]) == set(cmd.configured_mix())


def test_two_clip_run_trains_resumes_and_evaluates(tmp_path: Path) -> None:
    proc = run("contactmimic.cli.train", "--task", "Contact-Multi", "--clips", *CLIPS,
               "--num-envs", "8", "--max-iterations", "1", "--device", "cpu",
               "--log-dir", str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (folder,) = (tmp_path / "contact_multi").iterdir()
    proc = run("contactmimic.cli.train", "--resume", str(folder / "resume.pt"),
               "--max-iterations", "2", "--device", "cpu")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (folder / "model_1.pt").is_file()
    meta = json.loads((folder / "run.json").read_text())
    assert "mixed" in meta["training_mix"]["started"]
    proc = run("contactmimic.cli.eval", "--checkpoint", str(folder / "model_1.pt"),
               "--episodes", "1", "--max-steps", "3", "--device", "cpu", "--quiet")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for motion in ("Sit-And-Squat", "Lean-Backrest-I"):
        assert f"## {motion}" in proc.stdout
        result = json.loads((folder / "eval" / motion / "results.json").read_text())
        assert result["motion"] == motion and set(result["sets"]) >= {"near_on", "near_off"}
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint", str(folder / "model_1.pt"),
                              "--motion", "Sit", "--steps", "2", "--device", "cpu"))
    assert "Sit-And-Squat" in line and "Lean-Backrest-I" in line
    proc = run("contactmimic.cli.play", "--checkpoint", str(folder / "model_1.pt"),
               "--motion", "Lean-Backrest-I", "--steps", "3", "--device", "cpu", "--quiet")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def test_contact_multi_needs_two_clips() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--task", "Contact-Multi", "--clips",
                              CLIPS[0], "--device", "cpu"))
    assert "--clips" in line
