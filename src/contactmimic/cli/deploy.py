"""cm-deploy: a shipped onboard-only ``policy.onnx`` driving the Unitree G1 (or its twin,
cm-deploy-sim) over Unitree's low-level DDS topics: damping, a ramp to the reference's first
pose, the policy at 50 Hz, damping at the end (docs/deploy.md). Imports neither torch nor
warp."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contactmimic.cli.args import Parser, count, positive_float, summary
from contactmimic.cli.common import run_cli
from contactmimic.errors import ContactMimicError

if TYPE_CHECKING:
    from contactmimic.deploy.controller import DdsController


def build_parser() -> Parser:
    p = Parser(prog="cm-deploy", description=summary(__doc__))
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--policy", type=Path, help="a shipped folder: policies/<Task>")
    src.add_argument("--onnx", type=Path, help="an exported policy.onnx (with --clip)")
    p.add_argument("--dds", action="store_true",
                   help="drive the robot through rt/lowstate and rt/lowcmd (unitree_hg)")
    p.add_argument("--interface", default="lo",
                   help="network interface of the robot (default lo: a twin on this machine)")
    p.add_argument("--domain-id", type=count(0, 232), default=0, help="DDS domain (default 0)")
    p.add_argument("--clip", type=Path, help="the reference clip (default: the policy's)")
    p.add_argument("--scene", type=Path, help="MJCF of the robot (default: scene.xml beside "
                   "the ONNX file; its kinematics turn the IMU and encoders into the anchor's "
                   "orientation)")
    p.add_argument("--contact", choices=("clip", "on", "off"), default="clip",
                   help="contact label to start with (default: the clip's)")
    p.add_argument("--toggle", action="append", default=[], metavar="TIME:MODE",
                   help="switch the label at TIME seconds of the policy, e.g. 3.0:off")
    p.add_argument("--damping-s", type=float, default=1.0, help="damping first (default 1 s)")
    p.add_argument("--ramp-s", type=float, default=3.0,
                   help="ramp to the reference's first pose (default 3 s)")
    p.add_argument("--state-timeout-ms", type=positive_float, default=100.0,
                   help="no low state for this long: damping and stop (default 100)")
    p.add_argument("--connect-timeout", type=positive_float, default=5.0, metavar="S",
                   help="wait this long for the first low state (default 5 s)")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="stop (damping) after S seconds from the first state (default: the "
                   "stop key)")
    p.add_argument("--record", type=Path, metavar="FILE.npz",
                   help="write what was sent, per policy tick, and the link's counts")
    return p


def main() -> int:
    args = build_parser().parse_args()
    if not args.dds:
        raise ContactMimicError("cm-deploy drives the robot over DDS: pass --dds (the "
                                "in-process check of a policy is cm-deploy-check)")
    from contactmimic.deploy.check import resolve_files, resolve_onnx
    from contactmimic.deploy.contract import parse_contract, require_onboard
    from contactmimic.deploy.controller import DdsController, Operator
    from contactmimic.deploy.dds import DdsLink
    from contactmimic.deploy.episode import LabelSchedule, OnnxPolicy, parse_toggle
    from contactmimic.deploy.keys import HELP, KeyReader
    from contactmimic.deploy.safety import g1_safety
    from contactmimic.deploy.unitree_hg import TOPIC_LOWCMD, TOPIC_LOWSTATE, LowCmd_, LowState_
    from contactmimic.motion.clip import load_clip

    onnx = resolve_onnx(args.policy, args.onnx)
    policy = OnnxPolicy(onnx)
    contract = parse_contract(policy.metadata)
    require_onboard(contract, str(onnx))
    files = resolve_files(onnx, args.clip, args.scene, contract.clip)
    clip = load_clip(files.clip, expected_joint_names=contract.joint_names)
    schedule = LabelSchedule(args.contact, tuple(parse_toggle(t) for t in args.toggle))
    safety = g1_safety(contract, damping_s=args.damping_s, ramp_s=args.ramp_s,
                       state_timeout_s=args.state_timeout_ms / 1000.0)
    link = DdsLink(args.interface, args.domain_id, TOPIC_LOWCMD, LowCmd_, TOPIC_LOWSTATE,
                   LowState_)
    controller = DdsController(policy, contract, clip, files.scene, link, safety, schedule)
    where = f"domain {args.domain_id}, interface {args.interface}"
    print(f"cm-deploy: {contract.task} on {where}; waiting for the robot's low state",
          flush=True)
    controller.wait_for_state(args.connect_timeout, where)
    operator = Operator()
    keys = KeyReader(operator)
    if keys.active:
        print(HELP, flush=True)
    phases: list[str] = []

    def on_tick(phase: str) -> None:
        if not phases or phases[-1] != phase:
            phases.append(phase)
            print(f"{phase}", flush=True)

    try:
        why = controller.run(args.duration, operator, on_tick)
    finally:
        keys.close()
        if args.record is not None:
            write_record(args.record, controller)
    s = controller.stats.as_dict()
    print(f"stopped ({why}): {len(controller.log.tick)} policy ticks; low state: "
          f"{s['received']} received, {s['lost']} lost, {s['out_of_order']} out of order, "
          f"{s['crc_errors']} bad CRC", flush=True)
    return 130 if why == "interrupted" else 0


def write_record(path: Path, controller: DdsController) -> None:
    import numpy as np

    log = controller.log
    # Any: numpy's stub would read a key of these for savez's allow_pickle
    state: dict[str, Any] = {f"state_{k}": v for k, v in controller.stats.as_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, tick=np.array(log.tick), seq=np.array(log.seq), frame=np.array(log.frame),
             label=np.array(log.label), targets=np.array(log.targets),
             sent=np.array(log.sent), clamped=log.clamped, commands=controller.seq,
             torch_or_warp=any(m in sys.modules for m in ("torch", "warp")),
             **state)


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
