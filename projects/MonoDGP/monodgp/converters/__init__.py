# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Dataset converters (info-file generation) for MonoDGP."""
from .kitti_mono import (build_cam_instances, build_images_info,
                         build_instances, build_lidar_points_info,
                         build_metainfo, compute_difficulty,
                         create_kitti_mono_infos, get_frame_info,
                         parse_label_file, read_image_size,
                         read_imageset_file)

__all__ = [
    'read_imageset_file', 'parse_label_file', 'compute_difficulty',
    'read_image_size', 'build_images_info', 'build_lidar_points_info',
    'build_instances', 'build_cam_instances', 'build_metainfo',
    'get_frame_info', 'create_kitti_mono_infos'
]
