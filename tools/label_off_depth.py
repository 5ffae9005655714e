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

import torch

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import cpu_torch_threads, default_warp_cache, run_cli
from contactmimic.errors import ContactMimicError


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
    from contactmimic.managers.command_protocols import ContactReference
    from contactmimic.rl.policy_loader import PlaySettings, load_policy, policy_file
    from contactmimic.tasks.contact.mdp import contact_terms

    wp.init()
    path = policy_file(None, args.policy)
    loaded = load_policy(path, "cpu", PlaySettings(num_envs=args.worlds, obs_noise=False,
                                                   seed=args.seed))
    env = loaded.env
    cmd = env.command_manager.find(ContactReference)
    third = torch.arange(args.worlds) * 3 // args.worlds
    sets = {"near + off (object there)": third == 0, "removed (no object)": third == 1,
            "near + on": third == 2}

    def place(worlds: torch.Tensor) -> None:
        off, removed, on = sets.values()
        cmd.start_episode(worlds & off, 0, flip=True)
        cmd.start_episode(worlds & removed, 0, removed=True)
        cmd.start_episode(worlds & on, 0)

    obs = start_episodes(env, place)
    steps = cmd.num_frames - 1 if args.steps is None else min(args.steps, cmd.num_frames - 1)
    robot_z, ref_z, touching = [], [], []
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, _, _ = env.step(loaded.policy(obs))
            robot_z.append(cmd.robot_body_pos_w[:, 0, 2].clone())  # the root body
            ref_z.append(cmd.body_pos_w[:, 0, 2].clone())
            touching.append(contact_terms.actual_contact(env).any(-1).sum(-1).float())
    robot, ref, touch = torch.stack(robot_z), torch.stack(ref_z), torch.stack(touching)
    low = ref[:, 0] < ref[:, 0].min() + 0.05
    print(f"{loaded.spec.name}, iteration {loaded.iterations}, {steps} steps, {int(low.sum())} "
          f"frames with the reference root within 5 cm of its lowest ({float(ref.min()):.3f} m)")
    print("| set | root - reference, cm: mean (p10, p90) | bodies touching the object |")
    print("|---|---|---|")
    for name, worlds in sets.items():
        dz = 100.0 * (robot[:, worlds] - ref[:, worlds])[low]
        print(f"| {name} | {float(dz.mean()):+.1f} ({float(dz.quantile(0.1)):+.1f}, "
              f"{float(dz.quantile(0.9)):+.1f}) | {float(touch[:, worlds][low].mean()):.2f} |")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(run_cli(main))
