"""``cm-deploy-check --toggle TIME:MODE``: the label schedule switches at the time given,
the commanded labels the policy sees change at that step, and a toggle that no step of the
run reaches (past the clip's end, or past a --max-steps cap) is one error line saying the
clip's length, before MuJoCo is imported. On the shipped Sit-And-Squat policy's own files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from contactmimic.deploy.episode import LabelSchedule
from contactmimic.errors import ContactMimicError

REPO = Path(__file__).resolve().parents[1]
POLICY = REPO / "policies" / "Sit-And-Squat"
_PROBE = ("import runpy, sys\nsys.argv = ['cm-deploy-check'] + sys.argv[1:]\n"
          "try:\n    runpy.run_module('contactmimic.cli.deploy_check', run_name='__main__')\n"
          "except SystemExit as e:\n    code = e.code\n"
          "print('LOADED', sorted(m for m in ('torch', 'warp', 'mujoco') if m in sys.modules))\n"
          "raise SystemExit(code)\n")


def test_the_schedule_switches_at_the_given_times() -> None:
    schedule = LabelSchedule("clip", ((3.0, "off"), (1.0, "on")))
    assert [schedule.mode_at(t) for t in (0.0, 0.98, 1.0, 2.99, 3.0, 7.98)] == [
        "clip", "clip", "on", "on", "off", "off"]
    assert schedule.describe() == "clip, on from 1 s, off from 3 s"
    with pytest.raises(ContactMimicError, match="label mode 'sometimes'"):
        LabelSchedule("clip", ((1.0, "sometimes"),))


def test_the_commanded_labels_change_at_the_toggle_step() -> None:
    """Labels forced on, then off from 0.2 s (step 10 at 50 Hz): the policy's contact
    command is the task's pairs up to step 9 and none of them from step 10."""
    from contactmimic.deploy.check import DeployCheck, resolve_files
    from contactmimic.deploy.episode import OnnxPolicy, run_episode
    from contactmimic.deploy.observation import ObservationBuilder, ObservationInputs
    from contactmimic.deploy.plant import DeployPlant, Perturbation

    policy = OnnxPolicy(POLICY / "policy.onnx")
    files = resolve_files(POLICY / "policy.onnx", None, None, policy.metadata.get("clip", ""))
    check = DeployCheck.load(files, policy)
    contract = check.contract
    assert contract.contact is not None and contract.control_dt == pytest.approx(0.02)
    task_bodies = contract.contact.task_mask().max(-1)  # (B,): 1 where a task pair is
    assert task_bodies.sum() > 0
    # the clip's own labels leave the task pairs off in its first frames (standing)
    labels = check.clip.contact_labels
    assert labels is not None and (labels[:14].max(-1) * task_bodies).sum() == 0

    plant = DeployPlant(files.scene, contract, 1000.0, Perturbation(), seed=0)
    commands: list[np.ndarray] = []

    class Recording(ObservationBuilder):
        def build(self, inputs: ObservationInputs) -> np.ndarray:
            assert inputs.contact_command is not None
            commands.append(inputs.contact_command.copy())
            return super().build(inputs)

    builder = Recording(contract, plant.model, check.clip)
    schedule = LabelSchedule("on", ((0.2, "off"),))
    log = run_episode(contract, plant, builder, policy, check.clip, schedule, max_steps=14)
    assert len(log.body_pos) == 14 and len(commands) == 14
    for k, command in enumerate(commands):
        on = (command * task_bodies).sum()
        assert on == (task_bodies.sum() if k < 10 else 0), (k, command)


def test_a_toggle_no_step_reaches_is_an_error_naming_the_length() -> None:
    from contactmimic.deploy.episode import check_toggles

    check_toggles([(7.98, "off")], 400, 0.02, 400)  # the last step: accepted
    with pytest.raises(ContactMimicError, match=r"past the clip's end: the clip is 8\.00 s"):
        check_toggles([(7.99, "off")], 400, 0.02, 400)
    with pytest.raises(ContactMimicError, match=r"--max-steps 10 stops at 0\.20 s of the 8\.00"):
        check_toggles([(3.0, "off")], 10, 0.02, 400)


def test_a_toggle_past_the_clip_is_one_line_before_any_episode(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", _PROBE, "--policy", str(POLICY), "--toggle",
                           "99:off", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0] == ("error: toggle 99:off is past the clip's end: the clip is 8.00 s long "
                        "(400 steps at 50 Hz); give a TIME of at most 7.98 s (its last step)")
    assert proc.stdout.strip().splitlines()[-1] == "LOADED []"
