"""cm-deploy-sim: the G1's twin for cm-deploy: C MuJoCo with the shipped scene.xml at 1 kHz in
real time, publishing rt/lowstate from its IMU and encoders and applying each rt/lowcmd
through the motor PD, with the motor drivers' watchdog (docs/deploy.md). Imports neither
torch nor warp."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from contactmimic.cli.args import Parser, count, positive_float, summary
from contactmimic.cli.common import run_cli
from contactmimic.errors import ContactMimicError


def build_parser() -> Parser:
    p = Parser(prog="cm-deploy-sim", description=summary(__doc__))
    p.add_argument("--dds", action="store_true",
                   help="serve rt/lowstate and rt/lowcmd (unitree_hg) over DDS")
    p.add_argument("--clip", type=Path, required=True,
                   help="the clip whose first frame the robot (and object) start on")
    p.add_argument("--scene", type=Path,
                   help="MJCF of the scene (default: --policy's scene.xml)")
    p.add_argument("--policy", type=Path, help="a shipped folder whose scene.xml to use")
    p.add_argument("--interface", default="lo", help="network interface (default lo)")
    p.add_argument("--domain-id", type=count(0, 232), default=0, help="DDS domain (default 0)")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="stop after S seconds of twin time (default: Ctrl-C)")
    p.add_argument("--watchdog-ms", type=positive_float, default=50.0,
                   help="no command for this long: the motors damp (default 50)")
    p.add_argument("--band-s", type=float, default=3.0,
                   help="the elastic band holds the pelvis this long after the first command "
                   "(default 3; 0: no band)")
    p.add_argument("--state-rate", type=positive_float, default=500.0, metavar="HZ",
                   help="low state rate (default 500, the G1's; a divisor of 1000)")
    p.add_argument("--record", type=Path, metavar="FILE.npz",
                   help="write each published state's tick and full MuJoCo state")
    return p


def main() -> int:
    args = build_parser().parse_args()
    if not args.dds:
        raise ContactMimicError("cm-deploy-sim serves the robot's DDS topics: pass --dds")
    every = 1000.0 / args.state_rate
    if abs(every - round(every)) > 1e-9:
        raise ContactMimicError(f"--state-rate {args.state_rate:g} does not divide the 1 kHz "
                                "physics; use e.g. 500 or 250")
    scene = args.scene or (args.policy / "scene.xml" if args.policy else None)
    if scene is None or not scene.is_file():
        raise ContactMimicError(f"scene {scene} not found; pass --scene or --policy "
                                "policies/<Task>")
    if not args.clip.is_file():
        raise ContactMimicError(f"clip {args.clip} not found")
    from contactmimic.deploy.dds import DdsLink
    from contactmimic.deploy.twin import Twin, TwinCfg, TwinLog, run_realtime
    from contactmimic.deploy.unitree_hg import TOPIC_LOWCMD, TOPIC_LOWSTATE, LowCmd_, LowState_
    from contactmimic.motion.clip import load_clip

    twin = Twin(scene, load_clip(args.clip), TwinCfg(
        state_every=round(every), watchdog_s=args.watchdog_ms / 1000.0, band_s=args.band_s))
    link = DdsLink(args.interface, args.domain_id, TOPIC_LOWSTATE, LowState_, TOPIC_LOWCMD,
                   LowCmd_)
    print(f"cm-deploy-sim: serving rt/lowstate on domain {args.domain_id}, interface "
          f"{args.interface}", flush=True)
    log = TwinLog() if args.record is not None else None
    try:
        result = run_realtime(twin, link, args.duration, log)
    except KeyboardInterrupt:
        result = {"sim_s": twin.time_s, **twin.stats.as_dict()}
    if log is not None:
        import numpy as np

        args.record.parent.mkdir(parents=True, exist_ok=True)
        np.savez(args.record, tick=np.array(log.tick), qpos=np.array(log.qpos),
                 qvel=np.array(log.qvel), commanded_q=np.array(log.commanded_q),
                 command_seq=np.array(log.command_seq), command_q=np.array(log.command_q),
                 **dict[str, Any](result))
    print("stopped: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                  for k, v in result.items()), flush=True)
    return 0


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
