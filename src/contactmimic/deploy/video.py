"""An MP4 of a deploy-check episode from the plant's own C MuJoCo state (no env)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from contactmimic.deploy.plant import DeployPlant
from contactmimic.utils.render import open_renderer, side_azimuth, tracking_camera, write_mp4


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
        self.renderer.close()
        return write_mp4(self.path, self.frames, fps)
