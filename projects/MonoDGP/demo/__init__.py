# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The CPU demo's data: a synthetic KITTI-format set rendered without a
download (:mod:`.synthetic_kitti`, run by ``tools/demo.py`` and
``tools/dataset_converters/create_demo_data.py``). Not part of the plugin
package."""
