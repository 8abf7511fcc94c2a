# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Measurement and comparison code of the repository's tools
(``tools/analysis_tools/``, ``tools/misc/gpu_check.py``) and tests: not
part of the plugin package (``projects/MonoDGP/monodgp``), never installed.

- :mod:`.synthetic_batch`: KITTI-shaped random batches with the metainfo
  (and ground truth) the MonoDGP, SMOKE, PGD and MonoFlex heads read;
- :mod:`.model_calls`: building any mmdet3d monocular detector from its
  config and running its predict / loss / network forward (with the
  workaround of mmdet3d 1.4.0's broken ``MonoFlexHead``);
- :mod:`.benchmark`: parameters, MACs, latency, training step, memory;
- :mod:`.gpu_checks`: the checks of ``tools/misc/gpu_check.py``;
- :mod:`.precision_diff`: what bf16 or an exported graph changes in the
  raw outputs;
- :mod:`.kitti_eval`: a synthetic KITTI evaluation and timers of
  mmdet3d's KITTI eval stages;
- :mod:`.waymo_synthetic`, :mod:`.waymo_eval`: synthetic Waymo sets and
  the timing of the Waymo metric beside the official op;
- :mod:`.depth_error`: the Car AP a given depth error costs;
- :mod:`.official_outputs`: golden files of the official code's raw
  outputs and the plugin's comparison with them;
- :mod:`.machine`: the CPU the numbers were measured on.

Nothing is imported here: each module is imported where it is used.
"""
