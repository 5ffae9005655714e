"""The command-line tools as a user runs them (subprocesses, CPU, the real simulator)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path | None = None, timeout: float = 900, **env_vars: str
        ) -> subprocess.CompletedProcess:
    env = dict(os.environ, **env_vars)
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    env.setdefault("MUJOCO_GL", "egl")
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd or REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_list_shows_registered_tasks() -> None:
    proc = run("contactmimic.cli.train", "--list")
    assert proc.returncode == 0, proc.stderr
    assert "Track-Stand-Squat" in proc.stdout


def test_unknown_task_is_one_clear_line() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--task", "Track-Stand-Sqat"))
    assert "unknown task 'Track-Stand-Sqat'" in line
    assert "Track-Stand-Squat" in line and "cm-train --list" in line


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="needs a machine without GPU")
def test_missing_gpu_is_one_clear_line() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--device", "cuda"))
    assert "no CUDA GPU" in line and "--device cpu" in line


def test_resume_missing_checkpoint_is_one_clear_line(tmp_path: Path) -> None:
    line = one_error_line(run("contactmimic.cli.train", "--resume", str(tmp_path / "x.pt")))
    assert "no such checkpoint" in line


def test_play_missing_checkpoint_is_one_clear_line(tmp_path: Path) -> None:
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(tmp_path / "model_9.pt")))
    assert "not found" in line


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log_dir = tmp_path_factory.mktemp("runs")
    proc = run("contactmimic.cli.train", "--task", "Track-Stand-Squat", "--num-envs", "4",
               "--max-iterations", "2", "--device", "cpu", "--log-dir", str(log_dir),
               "--run-name", "ci")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    progress = [ln for ln in proc.stdout.splitlines() if ln.startswith("it ")]
    assert len(progress) == 2 and "steps/s" in progress[0] and "ETA" in progress[0]
    assert "Storing git diff" not in proc.stdout  # rsl-rl's line: the README names the file
    (run_dir,) = (log_dir / "track_stand_squat").iterdir()
    return run_dir


def test_train_writes_checkpoint_events_and_config(trained_run: Path) -> None:
    assert (trained_run / "model_1.pt").is_file()
    assert list(trained_run.glob("events.out.tfevents.*"))
    meta = json.loads((trained_run / "run.json").read_text())
    assert meta["task"] == "Track-Stand-Squat" and meta["num_envs"] == 4
    env_cfg = json.loads((trained_run / "env_cfg.json").read_text())
    assert env_cfg["rewards"]["motion_body_pos"]["weight"] == 1.0
    assert meta["contacts_per_world"] is None  # recorded for play / eval
    row = next(ln for ln in (REPO / "README.md").read_text().splitlines()
               if ln.startswith("| `cm-train --task T "))
    for entry in trained_run.iterdir():  # every file of the folder is in the README's list
        name = ("model_*.pt" if entry.name.startswith("model_") else "tensorboard events"
                if entry.name.startswith("events.") else entry.name + "/" * entry.is_dir())
        assert name in row, entry.name


def test_resume_continues_the_run_in_its_folder(trained_run: Path, tmp_path: Path) -> None:
    """A run copied to another place (as between machines) continues from its compact
    resume state: same task and settings, iterations 2 and 3 after 0 and 1, new events in
    the same folder, learning rate and sampling statistics carried over."""
    import shutil

    import torch

    moved = tmp_path / "moved_run"
    shutil.copytree(trained_run, moved)
    resume = moved / "resume.pt"
    state = torch.load(resume, weights_only=False)
    assert state["iter"] == 1 and "optimizer_state_dict" not in state
    assert resume.stat().st_size < 4e6  # small enough to move after every piece
    events_before = set(moved.glob("events.out.tfevents.*"))
    probe = tmp_path / "probe"  # tests/dist_probe.py: cm-train, the actor kept around learn
    probe.mkdir()
    proc = run("tests.dist_probe", "--resume", str(resume), "--max-iterations", "4",
               "--device", "cpu", PROBE_DIR=str(probe))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    seen = torch.load(probe / "rank0.pt", weights_only=False)
    for name, saved_param in state["actor_state_dict"].items():  # loaded before the update
        assert torch.equal(seen["before"][name], saved_param.cpu()), name
    assert not torch.equal(seen["after"]["mlp.0.weight"], seen["before"]["mlp.0.weight"])
    progress = [ln.split("|")[0].split()[1] for ln in proc.stdout.splitlines()
                if ln.startswith("it ")]
    assert progress == ["3/4", "4/4"]  # numbering continues
    assert (moved / "model_3.pt").is_file()
    assert set(moved.glob("events.out.tfevents.*")) > events_before
    meta = json.loads((moved / "run.json").read_text())
    assert meta["task"] == "Track-Stand-Squat" and meta["num_envs"] == 4
    assert [p["iterations"] for p in meta["pieces"]] == [2, 4]  # rl/run_pieces.py
    new = torch.load(moved / "model_3.pt", weights_only=False)
    assert new["iter"] == 3 and "learning_rate" in new["infos"]
    saved = state["infos"]["sampling_state"]["motion"]["bin_failed_count"]
    assert new["infos"]["sampling_state"]["motion"]["bin_failed_count"].shape == saved.shape
    line = one_error_line(run("contactmimic.cli.train", "--resume", str(resume), "--task",
                              "Sit-And-Squat", "--device", "cpu"))
    assert "is a Track-Stand-Squat run but --task is Sit-And-Squat" in line


def test_play_and_eval_rebuild_the_trained_contact_buffer() -> None:
    from contactmimic.registry import get_task
    from contactmimic.rl.policy_loader import env_cfg_for_run

    spec = get_task("Sit-And-Squat")
    default = spec.env_cfg().sim.contacts_per_world
    run_info = {"task": spec.name, "contacts_per_world": 321}
    assert env_cfg_for_run(spec, run_info).sim.contacts_per_world == 321
    assert env_cfg_for_run(spec, {"task": spec.name}).sim.contacts_per_world == default


def test_play_writes_video_and_onnx(trained_run: Path, tmp_path: Path) -> None:
    import imageio.v2 as imageio
    import onnx

    video, policy = tmp_path / "v.mp4", tmp_path / "policy.onnx"
    proc = run("contactmimic.cli.play", "--checkpoint", str(trained_run / "model_1.pt"),
               "--device", "cpu", "--num-envs", "1", "--steps", "20", "--video", str(video),
               "--export-onnx", str(policy))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    frames = [frame for frame in imageio.get_reader(str(video))]  # list() fails: len is inf
    assert len(frames) == 20 and frames[0].shape == (480, 640, 3)
    assert frames[10].std() > 5.0  # a rendered scene, not a blank frame
    model = onnx.load(str(policy))
    onnx.checker.check_model(model)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["joint_names"].split(",")[0] == "left_hip_pitch_joint"
    assert len(json.loads(meta["kp"])) == 29
    layout = json.loads(meta["observation_layout"])
    assert sum(w for _, w in layout) == model.graph.input[0].type.tensor_type.shape.dim[1].dim_value


def sigterm_after_first_iteration(args: list[str], timeout: float) -> tuple[int, str, str]:
    """Run ``cm-train ARGS`` and send it SIGTERM once its first progress line is out;
    returns its exit code, the rest of its stdout and its stderr."""
    import signal

    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    proc = subprocess.Popen([sys.executable, "-m", "contactmimic.cli.train", *args], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("it "):
                proc.send_signal(signal.SIGTERM)
                break
        out, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    return proc.returncode, out, err


def train_run(log_dir: Path, task: str, iterations: int) -> Path:
    """The run folder of ``cm-train --task task`` with 2 worlds on the CPU."""
    proc = run("contactmimic.cli.train", "--task", task, "--num-envs", "2",
               "--max-iterations", str(iterations), "--device", "cpu", "--log-dir", str(log_dir))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (run_json,) = log_dir.rglob("run.json")  # <experiment>/<date>/run.json
    return run_json.parent


@pytest.fixture(scope="module")
def contact_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train_run(tmp_path_factory.mktemp("contact_runs"), "Sit-And-Squat", 2)


def test_eval_writes_json_markdown_and_plots(contact_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    proc = run("contactmimic.cli.eval", "--checkpoint", str(contact_run / "model_1.pt"),
               "--episodes", "2", "--max-steps", "40", "--device", "cpu", "--probe",
               "--out", str(out))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads((out / "results.json").read_text())
    assert set(result["sets"]) == {"near_on", "far_off", "near_off", "far_on"}
    for metrics in result["sets"].values():
        assert set(metrics) >= {"contact_bodies", "contact_impulse_Ns", "key_joint_torque_Nm",
                                "mpjpe_cm", "failure_rate"}
        # 0.8 s from on the reference, before the chair (measured 3.3-4.4 cm, -3.7 to -5.7 N m):
        # centimetres, not a fall's decimetres; the hip holds the torso within its 88 N m
        assert 0.5 < metrics["mpjpe_cm"]["mean"] < 15.0, metrics["mpjpe_cm"]
        assert 0.5 < -metrics["key_joint_torque_Nm"]["mean"] < 88.0, metrics
        assert metrics["failure_rate"]["mean"] == 0.0
    assert result["ref_contact_bodies"]["near_on"] > 0.0
    assert {"input_f1", "layer2_f1", "chance_f1", "reference_label_f1"} <= set(result["probe"])
    table = (out / "results.md").read_text()
    assert "near + on" in table and "far + on" in table and "| Ref |" in table and "Ref = " in table
    for key in ("contact_bodies", "contact_impulse_Ns", "key_joint_torque_Nm"):
        assert (out / f"arrows_{key}.png").stat().st_size > 10_000


def test_eval_mismatched_checkpoint_is_one_clear_line(contact_run: Path, tmp_path: Path
                                                      ) -> None:
    import shutil

    import torch

    bad = tmp_path / "bad_run"
    shutil.copytree(contact_run, bad)
    meta = json.loads((bad / "run.json").read_text())
    meta["task"] = "Sit-And-Squat-Keypoint-Only"  # a different observation layout
    (bad / "run.json").write_text(json.dumps(meta))
    line = one_error_line(run("contactmimic.cli.eval", "--checkpoint", str(bad / "model_1.pt"),
                              "--episodes", "2", "--device", "cpu"))
    assert "was trained on task Sit-And-Squat, not Sit-And-Squat-Keypoint-Only" in line
    state = torch.load(bad / "model_1.pt", weights_only=False)
    del state["infos"]["task"]  # a file from before checkpoints recorded their task
    torch.save(state, bad / "model_1.pt")
    line = one_error_line(run("contactmimic.cli.eval", "--checkpoint", str(bad / "model_1.pt"),
                              "--episodes", "2", "--device", "cpu"))
    assert "does not fit task Sit-And-Squat-Keypoint-Only" in line
    assert "another observation layout: actor term" in line  # names the first difference
    assert "must be retrained (cm-train --task Sit-And-Squat-Keypoint-Only)" in line
    meta["task"] = "No-Such-Task"
    (bad / "run.json").write_text(json.dumps(meta))
    line = one_error_line(run("contactmimic.cli.eval", "--checkpoint", str(bad / "model_1.pt")))
    assert "unknown task 'No-Such-Task'" in line


def test_play_contact_override(contact_run: Path) -> None:
    proc = run("contactmimic.cli.play", "--checkpoint", str(contact_run / "model_1.pt"),
               "--device", "cpu", "--steps", "5", "--contact", "off")
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(contact_run / "model_1.pt"), "--device", "cpu", "--steps",
                              "5", "--contact", "on", "--contact-bodies", "nose"))
    assert "unknown contact bodies ['nose']" in line
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(contact_run / "model_1.pt"), "--device", "cpu", "--steps",
                              "5", "--keypoints", "far"))
    assert "Sit-And-Squat has no far keypoints" in line and "--contact off" in line
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(contact_run / "model_1.pt"), "--augment", "--remove-object"))
    assert "--augment draws the keypoints and the object per episode" in line
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(contact_run / "model_1.pt"), "--viewer", "--keypoints", "far"))
    assert "the viewer chooses keypoints and object on its page" in line


def test_shipped_policy_plays_and_evaluates(contact_run: Path, tmp_path: Path) -> None:
    """tools/ship_policy.py turns a run into a policies/<Task> folder (actor only, ONNX,
    run.json, curve) that cm-play and cm-eval load with --policy."""
    out = tmp_path / "policies" / "Sit-And-Squat"
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "ship_policy.py"),
                           str(contact_run), "--out", str(out)], cwd=REPO, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    import torch

    policy = torch.load(out / "policy.pt", weights_only=False)
    assert "critic_state_dict" not in policy and "optimizer_state_dict" not in policy
    assert (out / "policy.pt").stat().st_size < 3e6
    assert (out / "policy.onnx").stat().st_size > 10_000
    meta = json.loads((out / "run.json").read_text())
    assert meta["task"] == "Sit-And-Squat" and meta["iterations"] == 2
    assert (out / "curve.md").read_text().startswith(
        "# Sit-And-Squat: training curve\n\n`model_1.pt`: 2 PPO iterations of the 2 asked for "
        "(2 envs on cpu)")
    proc = run("contactmimic.cli.eval", "--policy", str(out), "--episodes", "2",
               "--max-steps", "10", "--device", "cpu", "--out", str(tmp_path / "eval"))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert result["obs_noise"] is False and result["trained"]["iterations"] == 2
    page = tmp_path / "docs" / "results.md"  # the results page over every shipped folder
    proc = run("contactmimic.cli.eval", "--all", str(tmp_path / "policies"), "--episodes", "2",
               "--max-steps", "10", "--device", "cpu", "--results-md", str(page))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    text = page.read_text()
    assert "## Sit-And-Squat\n" in text and "2 PPO iterations" in text
    assert "The paper:" in text and "| near + on | 0.53 ± 0.51 | 1.28 |" in text
    assert "### Contact control" in text and "### Against the paper's direction" in text
    assert (out / "eval" / "results.json").is_file()
    line = one_error_line(run("contactmimic.cli.play", "--policy", str(tmp_path / "nowhere")))
    assert "no such folder" in line and "tools/ship_policy.py RUN_DIR" in line


def test_sigterm_saves_a_checkpoint_and_says_where(tmp_path: Path) -> None:
    """A real SIGTERM (a scheduler's preemption) once the first iteration is logged: the
    run stops at the next env step, saves that iteration and names the file and the way
    on, without a traceback; what was written before stays."""
    import signal

    import torch

    returncode, out, err = sigterm_after_first_iteration(
        ["--num-envs", "2", "--max-iterations", "50", "--device", "cpu", "--log-dir",
         str(tmp_path)], timeout=300)
    assert returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err and "SIGTERM: stopping and saving" in err
    (run_dir,) = (tmp_path / "track_stand_squat").iterdir()
    last = out.strip().splitlines()[-1]
    assert last == (f"SIGTERM: saved {run_dir / 'model_0.pt'} (continue with cm-train "
                    f"--resume {run_dir / 'resume.pt'})")
    assert torch.load(run_dir / "model_0.pt", weights_only=False)["iter"] == 0
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["interrupted"] == "SIGTERM" and meta["iterations"] == 1
    assert (run_dir / "env_cfg.json").is_file() and list(run_dir.glob("events.out.tfevents.*"))


COUNT_OPTIONS = [
    ("contactmimic.cli.train", "--num-envs", "0", "1 or more"),
    ("contactmimic.cli.train", "--num-envs", "-3", "1 or more"),
    ("contactmimic.cli.train", "--max-iterations", "0", "1 or more"),
    ("contactmimic.cli.train", "--save-interval", "ten", "not a whole number"),
    ("contactmimic.cli.train", "--contacts-per-world", "0", "1 or more"),
    ("contactmimic.cli.train", "--constraints-per-world", "-1", "1 or more"),
    ("contactmimic.cli.train", "--seed", "-1", "from 0 to 4294967295"),
    ("contactmimic.cli.play", "--num-envs", "0", "1 or more"),
    ("contactmimic.cli.play", "--steps", "0", "1 or more"),
    ("contactmimic.cli.play", "--port", "70000", "from 1 to 65535"),
    ("contactmimic.cli.eval", "--episodes", "0", "1 or more"),
    ("contactmimic.cli.eval", "--max-steps", "0", "1 or more"),
]


@pytest.mark.parametrize(("module", "option", "value", "accepted"), COUNT_OPTIONS)
def test_count_options_are_checked_before_anything_is_written(
    tmp_path: Path, module: str, option: str, value: str, accepted: str
) -> None:
    """A count out of range is one error line naming the option and the accepted range;
    nothing is built or written (no run folder)."""
    extra = ["--log-dir", str(tmp_path / "logs")] if module.endswith("train") else []
    line = one_error_line(run(module, option, value, *extra, cwd=tmp_path, timeout=120))
    assert option in line and accepted in line, line
    assert not (tmp_path / "logs").exists()


def test_results_md_needs_all_and_a_file(tmp_path: Path) -> None:
    """Checked before any run is evaluated: without --all, or naming a folder."""
    line = one_error_line(run("contactmimic.cli.eval", "--results-md", str(tmp_path / "r.md")))
    assert "add --all" in line
    line = one_error_line(run("contactmimic.cli.eval", "--all", str(tmp_path), "--results-md",
                              str(tmp_path)))
    assert "is a folder" in line and "docs/results.md" in line


def test_tool_counts_are_checked_too() -> None:
    for tool, option, value in (("import_humoto.py", "--max-frames", "0"),
                                ("bench_env.py", "--num-envs", "0"),
                                ("show_clip.py", "--port", "0")):
        proc = subprocess.run([sys.executable, str(REPO / "tools" / tool), "x", option, value],
                              capture_output=True, text=True, timeout=120, cwd=REPO)
        assert option in one_error_line(proc)
