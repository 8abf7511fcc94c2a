# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Inference APIs of the MonoDGP plugin (used by ``tools/infer.py``), the
command-line conventions of its tools (:mod:`.cli`), and, imported where
used, the runner building (:mod:`.runner_builder`) and config switches
(:mod:`.tool_configs`) of ``tools/train.py``, ``tools/test.py`` and
``tools/demo.py``."""
from . import cli
from .cli import EXIT_BAD_INPUT, run_tool
from .inference import (DEFAULT_CLASSES, CalibError, ImageLoadError,
                        build_pipeline_input, cam2img_from_numbers,
                        draw_bev_boxes, draw_image_boxes, infer_and_save,
                        inference_mono_image, init_model, init_runtime_model,
                        kitti_result_lines, load_cam2img, load_config,
                        read_cam2img_file, read_image, result_protocol)

__all__ = [
    'CalibError', 'cam2img_from_numbers', 'read_cam2img_file', 'load_cam2img',
    'init_model', 'init_runtime_model', 'load_config', 'build_pipeline_input',
    'inference_mono_image',
    'kitti_result_lines', 'result_protocol',
    'draw_image_boxes',
    'draw_bev_boxes', 'read_image', 'infer_and_save', 'DEFAULT_CLASSES',
    'ImageLoadError', 'cli', 'run_tool', 'EXIT_BAD_INPUT'
]
