"""Benchmark: contact sensing through MuJoCo contact sensors vs the contact reduction.

    python tools/bench_contact_sensing.py --task Sit-And-Squat --num-envs 4096 --device cuda

Times ``Simulator.step`` (decimation substeps, CUDA graph on GPU) of the task's scene with
the robot at its keyframe, three ways:
- ``with_sensors``: MuJoCo contact sensors measuring the same pairs (one per pair of the
  scene's contact sensors and per (robot geom owner, object part geom),
  ``contact_sensor_editor``), evaluated by mujoco-warp at every substep;
- ``with_reduction``: no MuJoCo sensors; the env's contact sensing: every contact's force
  once per control step, reduced on device into the (body, other) slots of the scene's
  sensors and objects (``sim/contact_reduction.py``);
- ``no_sensing``: raw physics alone.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
from pathlib import Path

from contactmimic.bench.timing import device_name, timed
from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import default_warp_cache
from contactmimic.registry import get_task
from contactmimic.sim.contact_reduction import attach_reducer
from contactmimic.sim.contact_sensors import contact_sensor_editor
from contactmimic.sim.entities import scene_contact_slots
from contactmimic.sim.object_contacts import object_contact_pairs
from contactmimic.sim.robot import robot_model
from contactmimic.sim.scene import compile_scene
from contactmimic.sim.simulator import Simulator, resolve_device


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", default="Sit-And-Squat")
    p.add_argument("--num-envs", type=count(), default=64)
    p.add_argument("--device", default=None)
    p.add_argument("--steps", type=count(), default=100)
    p.add_argument("--warmup", type=count(0), default=10)
    p.add_argument("--json", default=None, help="write the result as JSON here")
    args = p.parse_args()
    default_warp_cache()  # warp reads it when it initialises, at the first kernel

    device = resolve_device(args.device)
    cfg = get_task(args.task).env_cfg()
    scene = cfg.scene
    pairs = tuple(p for sensor in scene.sensors.values() for p in sensor.pairs)
    for obj in scene.objects.values():
        pairs += object_contact_pairs(robot_model(cfg.robot), obj, cfg.robot.contact_bodies,
                                      cfg.robot.contact_geoms)
    result: dict[str, object] = {
        "date": datetime.date.today().isoformat(),
        "task": args.task,
        "device": device_name(device),
        "num_envs": args.num_envs,
        "decimation": cfg.sim.decimation,
        "contact_sensors": len(pairs),
    }
    for label in ("with_sensors", "with_reduction", "no_sensing"):
        extra = (contact_sensor_editor(pairs),) if label == "with_sensors" else ()
        sensed = dataclasses.replace(scene, editors=(*scene.editors, *extra))
        sim = Simulator(compile_scene(sensed), args.num_envs, device, cfg.sim)
        if label == "with_reduction":
            slots = scene_contact_slots(sim.mj_model, scene)
            attach_reducer(sim, slots)
            result["reduction_slots"] = len(slots)
        for _ in range(args.warmup):
            sim.step()
        seconds = timed(sim.step, args.steps, device)
        result[f"{label}_ms_per_step"] = 1e3 * seconds / args.steps
        result[f"{label}_steps_per_s"] = args.num_envs * args.steps / seconds
        del sim
    raw = result["no_sensing_ms_per_step"]
    result["sensor_share"] = 1.0 - raw / result["with_sensors_ms_per_step"]
    result["reduction_share"] = 1.0 - raw / result["with_reduction_ms_per_step"]
    print(json.dumps(result, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
