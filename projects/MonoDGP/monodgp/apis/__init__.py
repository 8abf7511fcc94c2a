# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""APIs of the MonoDGP plugin: the config loader (:mod:`.config`),
single-image inference (:mod:`.inference`, used by ``tools/infer.py``), the
command-line conventions of its tools (:mod:`.cli`), and, imported where
used, the runner building (:mod:`.runner_builder`) and config switches
(:mod:`.tool_configs`) of ``tools/train.py``, ``tools/test.py`` and
``tools/demo.py``. The calibration readers are ``intrinsics.py``'s, the
result lines ``evaluation/kitti_results.py``'s and the pictures
``visualization.py``'s; they are re-exported here for the tools."""
from . import cli
from ..evaluation import kitti_result_lines, result_protocol
from ..intrinsics import (CalibError, cam2img_from_numbers, load_cam2img,
                          read_cam2img_file)
from ..visualization import draw_bev_boxes, draw_image_boxes
from .cli import EXIT_BAD_INPUT, run_tool
from .config import load_config
from .inference import (ImageLoadError, build_pipeline_input, infer_and_save,
                        inference_mono_image, init_model, init_runtime_model,
                        read_image)

__all__ = [
    'CalibError', 'cam2img_from_numbers', 'read_cam2img_file', 'load_cam2img',
    'init_model', 'init_runtime_model', 'load_config', 'build_pipeline_input',
    'inference_mono_image', 'kitti_result_lines', 'result_protocol',
    'draw_image_boxes', 'draw_bev_boxes', 'read_image', 'infer_and_save',
    'ImageLoadError', 'cli', 'run_tool', 'EXIT_BAD_INPUT'
]
