"""Headless multi-camera rendering of a Metaworld scene with one mujoco.Renderer per process."""

from __future__ import annotations

import os

import mujoco
import numpy as np


class CameraRig:
    """Renders named cameras of one MuJoCo model at a fixed square size.

    Shadows, reflections and multi-sampling are off (about 5x faster at these
    sizes); `corner*` cameras are mounted upside down in Metaworld's scene, so
    their images are rotated 180 degrees to come out upright.
    """

    def __init__(self, model: mujoco.MjModel, size: int, fast: bool = True):
        """`fast=False` keeps MuJoCo's own shadows, reflections and multi-sampling (for comparison)."""
        default_samples = model.vis.quality.offsamples
        if fast:
            model.vis.quality.offsamples = 0  # read when the renderer's buffers are made
        try:
            self.renderer = mujoco.Renderer(model, size, size)
        except mujoco.FatalError as exc:
            raise RuntimeError(
                f"MuJoCo cannot render (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {exc}. Rendering needs EGL "
                "(libEGL, e.g. Debian's libegl1) and MUJOCO_GL=egl set before mujoco is first imported"
            ) from exc
        finally:
            model.vis.quality.offsamples = default_samples
        if fast:
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def render(self, data: mujoco.MjData, cameras: list[str]) -> dict[str, np.ndarray]:
        images = {}
        for camera in cameras:
            self.renderer.update_scene(data, camera=camera)
            image = self.renderer.render()
            images[camera] = np.ascontiguousarray(image[::-1, ::-1]) if camera.startswith("corner") else image.copy()
        return images

    def close(self) -> None:
        self.renderer.close()
