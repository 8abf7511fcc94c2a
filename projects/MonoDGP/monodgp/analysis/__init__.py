# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Measurements behind the analysis tools (``tools/analysis_tools/``,
``tools/misc/gpu_check.py``).

- :mod:`.synthetic_batch`: KITTI-shaped random batches with the metainfo
  (and ground truth) the MonoDGP, SMOKE, PGD and MonoFlex heads read;
- :mod:`.model_calls`: building any mmdet3d monocular detector from its
  config and running its predict / loss / network forward (with the
  workaround of mmdet3d 1.4.0's broken ``MonoFlexHead``);
- :mod:`.benchmark`: parameters, MACs, latency, training step, memory;
- :mod:`.precision_diff`: what bf16 or an exported graph changes in the
  raw outputs;
- :mod:`.kitti_eval_benchmark`: a synthetic KITTI evaluation and timers of
  mmdet3d's KITTI eval stages;
- :mod:`.depth_error`: the Car AP a given depth error costs;
- :mod:`.official_outputs`: golden files of the official code's raw
  outputs and the plugin's comparison with them;
- :mod:`.machine`: the CPU the numbers were measured on.

Nothing is imported here: each module is imported where it is used (the
package import stays free of the profiling and tracing dependencies).
"""
