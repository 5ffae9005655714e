"""How deep a contact policy goes with the contact label off, with and without the object:
one deterministic episode per world over the whole clip, from the same reference, a third
of the worlds near + off (the object there, its label off), a third with the object removed
(the label off too) and a third near + on (the clip's label). Per set, over the frames where
the reference root is within 5 cm of its lowest: the robot root's height minus the
reference's (mean, 10th and 90th percentile), and how many bodies touch the object (any
part, more than 1 N). The actor cannot tell the first two sets apart until it touches: a
policy that keeps off the object when told to sits higher in the first than in the third.

    python tools/label_off_depth.py --policy policies/Sit-And-Squat --worlds 48
"""

from __future__ import annotations

import numpy as np
import torch

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import cpu_torch_threads, default_warp_cache, run_cli
from contactmimic.errors import ContactMimicError

SETS = ("near + off (object there)", "removed (no object)", "near + on")
"""The sets, in the order of their blocks of worlds."""


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("--policy", required=True, help="a shipped policy folder or a model_N.pt")
    p.add_argument("--worlds", type=count(), default=48,
                   help="worlds, a third per set (a multiple of 3)")
    p.add_argument("--steps", type=count(), default=None, help="control steps (default: the clip)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if args.worlds % 3:
        raise ContactMimicError(
            f"--worlds {args.worlds}: pass a multiple of 3 (a third of the worlds per set)")
    default_warp_cache()
    cpu_torch_threads("cpu")
    import warp as wp

    from contactmimic.envs.episode_start import start_episodes
    from contactmimic.eval.metrics import low_root_heights, low_root_offset_cm
    from contactmimic.eval.rollout import episodes_of, record_episodes, set_worlds
    from contactmimic.managers.command_protocols import ContactReference
    from contactmimic.rl.policy_loader import PlaySettings, load_policy, policy_file

    wp.init()
    loaded = load_policy(policy_file(None, args.policy), "cpu",
                         PlaySettings(num_envs=args.worlds, obs_noise=False, seed=args.seed))
    env = loaded.env
    cmd = env.command_manager.find(ContactReference)
    sets = set_worlds(args.worlds, SETS)

    def place(worlds: torch.Tensor) -> None:
        for name, block in sets.items():
            mask = torch.zeros_like(worlds)
            mask[block] = True
            cmd.start_episode(worlds & mask, 0, flip=name == SETS[0], removed=name == SETS[1])

    rollout = record_episodes(env, loaded.policy, start_episodes(env, place),
                              loaded.spec.clip_key_joint(cmd.clip.metadata), args.steps)
    _, counted = low_root_heights(rollout)
    ref = rollout.ref_body_pos[:, :, rollout.pelvis_index, 2]
    print(f"{loaded.spec.name}, iteration {loaded.iterations}, {len(rollout.alive)} steps, "
          f"{int(counted[:, 0].sum())} with the reference root within 5 cm of its lowest "
          f"({float(ref.min()):.3f} m)")
    print("| set | root - reference, cm: mean (p10, p90) | bodies touching the object |")
    print("|---|---|---|")
    for name, block in sets.items():
        r = episodes_of(rollout, block)
        offset, counted = low_root_heights(r)
        touching = (r.force > r.threshold).any(-1).sum(-1)  # (T, E) bodies on any part
        dz = offset[counted]
        print(f"| {name} | {float(np.nanmean(low_root_offset_cm(r))):+.1f} "
              f"({float(np.quantile(dz, 0.1)):+.1f}, {float(np.quantile(dz, 0.9)):+.1f}) | "
              f"{float(touching[counted].mean()):.2f} |")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(run_cli(main))
