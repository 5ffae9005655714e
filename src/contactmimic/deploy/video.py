"""An MP4 of a deploy-check episode from the plant's own C MuJoCo state (no env)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from contactmimic.deploy.plant import DeployPlant
from contactmimic.utils.render import open_renderer, side_azimuth, tracking_camera


class PlantVideo:
    """Renders ``plant`` once per control step from a camera that follows the root body,
    placed side-on to the object as ``cm-play --video`` places it."""

    def __init__(self, plant: DeployPlant, path: Path, width: int = 640, height: int = 480) -> None:
        self.plant = plant
        self.path = Path(path)
        self.renderer = open_renderer(plant.model, height, width)
        self.root = plant.model.body(plant.contract.root_body).id
        self.camera = tracking_camera(self.root)
        self.option = mujoco.MjvOption()
        self.frames: list[np.ndarray] = []

    def capture(self) -> None:
        if not self.frames:  # placed from where the robot stands at the first frame
            d = self.plant.data
            obj = None if self.plant.object_body < 0 else d.xpos[self.plant.object_body, :2]
            self.camera.azimuth = side_azimuth(d.xpos[self.root, :2], obj)
        self.renderer.update_scene(self.plant.data, camera=self.camera, scene_option=self.option)
        self.frames.append(self.renderer.render().copy())

    def save(self, fps: float) -> Path:
        import imageio.v2 as imageio

        self.path.parent.mkdir(parents=True, exist_ok=True)
        # imageio types get_writer as its base class, which lacks the ffmpeg writer's calls
        writer: Any = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7,
                                         macro_block_size=16)
        with writer:
            for frame in self.frames:
                writer.append_data(frame)
        self.renderer.close()
        return self.path
