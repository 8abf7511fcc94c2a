# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Mono-only KITTI converter writing mmdet3d 1.4 (v2) info files.

mmdet3d's ``tools/create_data.py kitti`` needs the velodyne point clouds
(it counts LiDAR points per box and builds a GT database) and imports
nuscenes-devkit. This module reads only ``image_2``, ``calib`` and
``label_2`` and writes ``{prefix}_infos_{train,val,trainval,test}.pkl`` that
equal, field by field, what mmdet3d's ``create_kitti_info_file`` followed by
``update_infos_to_v2.update_kitti_infos`` produces, with these documented
differences:

- ``instances[i]['num_lidar_pts']`` is always ``-1`` (no point cloud is read;
  mmdet3d writes the number of LiDAR points inside the box, and ``-1`` for
  DontCare rows).
- ``lidar_points['lidar_path']`` names where the velodyne file would be
  (``'000007.bin'``); the file itself is neither needed nor checked.
- The test split gets ``cam_instances={'CAM2': []}`` next to
  ``instances=[]`` (mmdet3d omits ``cam_instances`` there). A
  ``fov_image_based`` KittiDataset on the test pkl still needs
  ``load_eval_anns=False``: mmdet3d 1.4's ``KittiDataset.parse_ann_info``
  raises ``IndexError`` on any frame whose ``cam_instances['CAM2']`` is
  empty (its empty-frame ``gt_bboxes_labels`` is a 0-d array).
- ``instances[i]['index']`` is a running index over the non-DontCare rows and
  ``-1`` for DontCare rows. mmdet3d numbers the first ``num_objects`` rows
  by position, which is the same for every real KITTI file because DontCare
  rows always come last.
- Malformed input raises :class:`KittiFormatError` (a ``ValueError``) whose
  message names the file and the line, where mmdet3d raises whatever the
  parsing happens to hit or maps unknown names to ``-1`` silently.
- ``ImageSets/trainval.txt`` is used when present; otherwise ``trainval`` is
  ``train + val``, as in mmdet3d. Missing split files are skipped with a
  warning.
"""
import os
import os.path as osp
import warnings
from concurrent import futures
from typing import Dict, List, Optional, Sequence, Tuple

import mmengine
import numpy as np
from mmdet3d.structures import points_cam2img
from mmdet3d.structures.ops import box_np_ops
from PIL import Image
from shapely.geometry import MultiPoint, Polygon
from shapely.geometry import box as shapely_box

from ..intrinsics import check_image_fits, check_intrinsics
from ..kitti_io import (CAM_KEY, CAM_KEYS, KITTI_CLASSES, KittiFormatError,
                        check_file, file_location, parse_calib_file,
                        read_fields, to_floats)

__all__ = [
    'read_imageset_file', 'parse_label_file', 'compute_difficulty',
    'read_image_size', 'build_images_info', 'build_lidar_points_info',
    'build_instances', 'build_cam_instances', 'build_metainfo',
    'get_frame_info', 'create_kitti_mono_infos'
]

DONT_CARE = 'DontCare'
# occlusion states kept in cam_instances (mmdet3d's ``occluded`` argument).
CAM_OCCLUSION = (0, 1, 2, 3)
SPLITS = ('train', 'val', 'trainval', 'test')
# KITTI evaluation limits per difficulty (easy, moderate, hard).
MIN_HEIGHT = (40, 25, 25)
MAX_OCCLUSION = (0, 1, 2)
MAX_TRUNCATION = (0.15, 0.3, 0.5)
# label_2 boxes are stored by their bottom centre; cam_instances and
# center_2d use the gravity centre.
BOTTOM_TO_GRAVITY = np.array([0.5, 0.5, 0.5]) - np.array([0.5, 1.0, 0.5])


def _read_imageset(path: str) -> List[Tuple[int, int]]:
    """Read an ImageSets file as a list of (frame id, line number)."""
    ids = []
    for lineno, fields in read_fields(path):
        if len(fields) != 1 or not fields[0].isdigit():
            raise KittiFormatError(
                f'{file_location(path, lineno)}: expected one integer frame '
                'id, '
                f'got {" ".join(fields)!r}')
        ids.append((int(fields[0]), lineno))
    return ids


def read_imageset_file(path: str) -> List[int]:
    """Read the frame ids listed in an ``ImageSets/*.txt`` file.

    Args:
        path (str): Path of the split file, one integer id per line.

    Returns:
        list[int]: The frame ids in file order.
    """
    return [idx for idx, _ in _read_imageset(path)]


def compute_difficulty(bbox: np.ndarray, occluded: np.ndarray,
                       truncated: np.ndarray) -> np.ndarray:
    """Compute KITTI difficulty levels as mmdet3d's converter does.

    A row is easy (0), moderate (1) or hard (2) from its label_2 box height,
    occlusion and truncation, and ``-1`` when it fits no level. The rule is
    applied to every row, DontCare included (occluded = truncated = -1, so a
    DontCare row taller than 40 px is "easy").

    Args:
        bbox (np.ndarray): label_2 boxes (x1, y1, x2, y2), shape (N, 4).
        occluded (np.ndarray): Occlusion states, shape (N, ).
        truncated (np.ndarray): Truncation ratios, shape (N, ).

    Returns:
        np.ndarray: int32 difficulty per row, shape (N, ).
    """
    height = bbox[:, 3] - bbox[:, 1]
    fits = [(occluded <= MAX_OCCLUSION[i]) & (height > MIN_HEIGHT[i]) &
            (truncated <= MAX_TRUNCATION[i]) for i in range(3)]
    easy = fits[0]
    moderate = np.logical_xor(fits[0], fits[1])
    hard = np.logical_xor(fits[2], fits[1])
    diff = np.full(len(bbox), -1, dtype=np.int32)
    diff[hard] = 2
    diff[moderate] = 1
    diff[easy] = 0
    return diff


def _parse_label_line(fields: List[str], classes: Sequence[str], path: str,
                      lineno: int) -> dict:
    """Parse one label_2 row (15 fields, or 16 with a score)."""
    if len(fields) not in (15, 16):
        raise KittiFormatError(
            f'{file_location(path, lineno)}: expected 15 fields (16 with '
            'score), '
            f'got {len(fields)}')
    name = fields[0]
    if name != DONT_CARE and name not in classes:
        raise KittiFormatError(
            f'{file_location(path, lineno)}: unknown class {name!r} '
            f'(known: {list(classes)} and {DONT_CARE!r})')
    values = to_floats(fields[1:], path, lineno)
    if not values[1].is_integer():
        raise KittiFormatError(
            f'{file_location(path, lineno)}: occluded must be an integer, '
            f'got {fields[2]!r}')
    h, w, length = values[7:10]
    return dict(
        name=name,
        truncated=values[0],
        occluded=int(values[1]),
        alpha=values[2],
        bbox=values[3:7],
        dimensions=[length, h, w],  # hwl in the file, lhw in mmdet3d
        location=values[10:13],
        rotation_y=values[13],
        score=values[14] if len(values) == 15 else 0.0)


def _stack_rows(rows: List[dict]) -> dict:
    """Turn parsed label rows into mmdet3d's dict of arrays."""
    annos = dict(
        name=np.array([r['name'] for r in rows], dtype=str),
        truncated=np.array([r['truncated'] for r in rows]),
        occluded=np.array([r['occluded'] for r in rows], dtype=np.int64),
        alpha=np.array([r['alpha'] for r in rows]),
        bbox=np.array([r['bbox'] for r in rows]).reshape(-1, 4),
        dimensions=np.array([r['dimensions'] for r in rows]).reshape(-1, 3),
        location=np.array([r['location'] for r in rows]).reshape(-1, 3),
        rotation_y=np.array([r['rotation_y'] for r in rows]),
        score=np.array([r['score'] for r in rows]))
    is_obj = annos['name'] != DONT_CARE
    index = np.full(len(rows), -1, dtype=np.int32)
    index[is_obj] = np.arange(is_obj.sum())
    annos['index'] = index
    annos['group_ids'] = np.arange(len(rows), dtype=np.int32)
    annos['difficulty'] = compute_difficulty(annos['bbox'], annos['occluded'],
                                             annos['truncated'])
    return annos


def parse_label_file(path: str,
                     classes: Sequence[str] = KITTI_CLASSES,
                     listed_in: Optional[str] = None) -> dict:
    """Parse a KITTI ``label_2/*.txt`` file.

    Args:
        path (str): Path of the label file.
        classes (Sequence[str]): Accepted class names besides ``DontCare``.
            Defaults to :data:`KITTI_CLASSES`.
        listed_in (str, optional): Where the frame was listed (used in the
            message of a missing-file error). Defaults to None.

    Returns:
        dict: mmdet3d-v1-style annotations: ``name``, ``truncated``,
        ``occluded``, ``alpha``, ``bbox`` (N, 4), ``dimensions`` (N, 3) in
        lhw order, ``location`` (N, 3) (bottom centre, camera frame),
        ``rotation_y``, ``score`` (0 without a 16th column), ``index``,
        ``group_ids`` and ``difficulty``.

    Raises:
        KittiFormatError: If the file is missing, a line has neither 15 nor
            16 fields, a value is not a number, the lines mix 15 and 16
            fields, or a class name is unknown.
    """
    check_file(path, 'label', listed_in)
    rows, first = [], None
    for lineno, fields in read_fields(path):
        rows.append(_parse_label_line(fields, classes, path, lineno))
        first = first or (lineno, len(fields))
        if len(fields) != first[1]:
            raise KittiFormatError(
                f'{file_location(path, lineno)}: {len(fields)} fields, but '
                'line '
                f'{first[0]} has {first[1]} (score column must be all or '
                'none)')
    return _stack_rows(rows)


def read_image_size(path: str,
                    listed_in: Optional[str] = None) -> Tuple[int, int]:
    """Read an image's (height, width) from its header.

    Args:
        path (str): Path of the image.
        listed_in (str, optional): Where the frame was listed (used in the
            message of a missing-file error). Defaults to None.

    Returns:
        tuple[int, int]: Height and width in pixels.
    """
    check_file(path, 'image', listed_in)
    try:
        with Image.open(path) as img:
            width, height = img.size
    except OSError as e:
        raise KittiFormatError(f'{path}: unreadable image ({e})') from None
    return int(height), int(width)


def build_images_info(calib: Dict[str, np.ndarray], img_name: str, height: int,
                      width: int) -> dict:
    """Build the v2 ``images`` entry (CAM0-CAM3 and ``R0_rect``).

    Dtypes follow mmdet3d: ``cam2img`` is the float64 P matrix, ``lidar2cam``
    is ``R0_rect @ Tr_velo_to_cam`` in float32 and ``lidar2img`` is
    ``P @ lidar2cam``.

    Args:
        calib (dict[str, np.ndarray]): Output of :func:`parse_calib_file`.
        img_name (str): Bare file name of the CAM2 image.
        height (int): CAM2 image height.
        width (int): CAM2 image width.

    Returns:
        dict: ``{'CAM0': {...}, ..., 'CAM3': {...}, 'R0_rect': 4x4 list}``;
        only CAM2 has ``img_path``, ``height``, ``width`` and ``lidar2cam``.
    """
    rect = calib['R0_rect'].astype(np.float32)
    lidar2cam = rect @ calib['Tr_velo_to_cam'].astype(np.float32)
    images = {}
    for i, cam in enumerate(CAM_KEYS):
        proj = calib[f'P{i}']
        cam_info = {}
        if cam == CAM_KEY:
            cam_info.update(img_path=img_name, height=height, width=width)
        cam_info['cam2img'] = proj.tolist()
        cam_info['lidar2img'] = (proj @ lidar2cam).tolist()
        if cam == CAM_KEY:
            cam_info['lidar2cam'] = lidar2cam.tolist()
        images[cam] = cam_info
    images['R0_rect'] = rect.tolist()
    return images


def build_lidar_points_info(calib: Dict[str, np.ndarray],
                            lidar_name: str) -> dict:
    """Build the v2 ``lidar_points`` entry without reading any point cloud.

    Args:
        calib (dict[str, np.ndarray]): Output of :func:`parse_calib_file`.
        lidar_name (str): Bare file name where the velodyne scan would be.

    Returns:
        dict: ``num_pts_feats`` (4), ``lidar_path``, ``Tr_velo_to_cam`` and
        ``Tr_imu_to_velo`` (float32 4x4 lists).
    """
    return dict(
        num_pts_feats=4,
        lidar_path=lidar_name,
        Tr_velo_to_cam=calib['Tr_velo_to_cam'].astype(np.float32).tolist(),
        Tr_imu_to_velo=calib['Tr_imu_to_velo'].astype(np.float32).tolist())


def _label_of(name: str, classes: Sequence[str]) -> int:
    """Return the class index of ``name``, -1 for DontCare."""
    return classes.index(name) if name in classes else -1


def _project_center(center: np.ndarray,
                    cam2img: np.ndarray) -> Tuple[List[float], float]:
    """Project one 3D point with mmdet3d's ``points_cam2img`` (float32)."""
    uvd = points_cam2img(center.reshape(1, 3), cam2img, with_depth=True)[0]
    return uvd[:2].tolist(), uvd[2].item()


def _instance(annos: dict, i: int, cam2img: np.ndarray,
              classes: Sequence[str]) -> dict:
    """The ``instances`` entry of label row ``i``."""
    loc, dims = annos['location'][i], annos['dimensions'][i]
    center_2d, depth = _project_center(loc + dims * BOTTOM_TO_GRAVITY, cam2img)
    label = _label_of(annos['name'][i], classes)
    return dict(
        bbox=annos['bbox'][i].tolist(),
        bbox_label=label,
        bbox_3d=np.concatenate([loc, dims,
                                annos['rotation_y'][i:i + 1]]).tolist(),
        bbox_label_3d=label,
        depth=depth,
        center_2d=center_2d,
        num_lidar_pts=-1,
        difficulty=annos['difficulty'][i].item(),
        truncated=annos['truncated'][i].item(),
        occluded=annos['occluded'][i].item(),
        alpha=annos['alpha'][i].item(),
        score=annos['score'][i].item(),
        index=annos['index'][i].item(),
        group_id=annos['group_ids'][i].item())


def build_instances(annos: dict,
                    cam2img: np.ndarray,
                    classes: Sequence[str] = KITTI_CLASSES) -> List[dict]:
    """Build the v2 ``instances`` list: one entry per label_2 row.

    DontCare rows are kept with ``bbox_label = bbox_label_3d = -1`` and
    ``index = -1``. ``center_2d`` and ``depth`` are the projection of the 3D
    gravity centre with ``cam2img`` (for DontCare rows that is the projection
    of the dummy -1000 location, as in mmdet3d). ``bbox_3d`` is the float64
    bottom-centre box ``[x, y, z, l, h, w, ry]``. ``num_lidar_pts`` is -1.

    Args:
        annos (dict): Output of :func:`parse_label_file`.
        cam2img (np.ndarray): 4x4 CAM2 projection matrix (P2).
        classes (Sequence[str]): Class names, their index is the label.
            Defaults to :data:`KITTI_CLASSES`.

    Returns:
        list[dict]: The instance dicts.
    """
    return [
        _instance(annos, i, cam2img, classes)
        for i in range(len(annos['name']))
    ]


def _project_corners(corners: np.ndarray, cam2img: np.ndarray) -> np.ndarray:
    """Project (N, 3) camera points to (N, 2) pixels in float64."""
    points = np.concatenate([corners.T, np.ones((1, len(corners)))])
    projected = cam2img @ points
    return (projected[:2] / projected[2:3]).T


def _hull_in_image(points: np.ndarray, width: int,
                   height: int) -> Optional[List[float]]:
    """Bounding box of the convex hull of ``points`` clipped to the image."""
    hull = MultiPoint(points.tolist()).convex_hull
    canvas = shapely_box(0, 0, width, height)
    if not hull.intersects(canvas):
        return None
    inter = hull.intersection(canvas)
    if not isinstance(inter, Polygon):
        warnings.warn('img_intersection is not an object of Polygon.')
        return None
    coords = np.array(inter.exterior.coords)
    return [
        float(coords[:, 0].min()),
        float(coords[:, 1].min()),
        float(coords[:, 0].max()),
        float(coords[:, 1].max())
    ]


def _projected_box(loc_center: np.ndarray, dims: np.ndarray, rot: float,
                   cam2img: np.ndarray, img_shape: Tuple[int, int]):
    """2D box of a 3D box's corners in front of the camera, clipped."""
    box3d = np.concatenate([loc_center, dims, [rot]]).astype(np.float32)
    corners = box_np_ops.center_to_corner_box3d(
        box3d[None, :3],
        box3d[None, 3:6],
        box3d[None, 6], (0.5, 0.5, 0.5),
        axis=1)[0]
    corners = corners[corners[:, 2] > 0]
    pixels = _project_corners(corners, cam2img)
    return _hull_in_image(pixels, width=img_shape[1], height=img_shape[0])


def _cam_instance(annos: dict, i: int, cam2img: np.ndarray,
                  img_shape: Tuple[int, int],
                  classes: Sequence[str]) -> Optional[dict]:
    """One ``cam_instances`` record, or None when mmdet3d drops the row."""
    if annos['name'][i] not in classes:
        return None
    if annos['occluded'][i] not in CAM_OCCLUSION:
        return None
    loc, dims = annos['location'][i], annos['dimensions'][i]
    rot = annos['rotation_y'][i]
    loc_center = loc + dims * BOTTOM_TO_GRAVITY
    bbox = _projected_box(loc_center, dims, rot, cam2img, img_shape)
    if bbox is None:
        return None
    center_2d, depth = _project_center(loc_center, cam2img)
    if depth <= 0:
        return None
    label = classes.index(annos['name'][i])
    return dict(
        bbox_label=label,
        bbox_label_3d=label,
        bbox=bbox,
        bbox_3d_isvalid=True,
        bbox_3d=np.concatenate([loc, dims, [rot]]).astype(np.float32).tolist(),
        velocity=-1,
        center_2d=center_2d,
        depth=depth)


def build_cam_instances(annos: dict,
                        cam2img: np.ndarray,
                        img_shape: Tuple[int, int],
                        classes: Sequence[str] = KITTI_CLASSES) -> List[dict]:
    """Build ``cam_instances['CAM2']`` as mmdet3d's converter does.

    This reproduces ``get_kitti_style_2d_boxes`` of
    ``mmdet3d.datasets.convert_utils`` (which imports nuscenes-devkit).

    Rows are kept when the class is known (DontCare is dropped), occluded is
    in {0, 1, 2, 3}, the convex hull of the projected 3D corners (those with
    z > 0) meets the image and the gravity centre has positive depth.
    ``bbox`` is the bounding box of that hull clipped to the image, **not**
    the label_2 box. ``bbox_3d`` is the bottom-centre box rounded to float32.
    There is no truncated / occluded / alpha field.

    Args:
        annos (dict): Output of :func:`parse_label_file`.
        cam2img (np.ndarray): 4x4 CAM2 projection matrix (P2).
        img_shape (tuple[int, int]): Image (height, width).
        classes (Sequence[str]): Class names, their index is the label.
            Defaults to :data:`KITTI_CLASSES`.

    Returns:
        list[dict]: Records with ``bbox_label``, ``bbox_label_3d``, ``bbox``,
        ``bbox_3d_isvalid``, ``bbox_3d``, ``velocity`` (-1), ``center_2d``
        and ``depth``.
    """
    records = [
        _cam_instance(annos, i, cam2img, img_shape, classes)
        for i in range(len(annos['name']))
    ]
    return [r for r in records if r is not None]


def get_frame_info(root_path: str,
                   sample_idx: int,
                   training: bool = True,
                   with_label: bool = True,
                   classes: Sequence[str] = KITTI_CLASSES,
                   listed_in: Optional[str] = None) -> dict:
    """Build the v2 info dict of one KITTI frame.

    Args:
        root_path (str): KITTI root holding ``training/`` and ``testing/``.
        sample_idx (int): Frame id, e.g. 7 for ``000007``.
        training (bool): Read from ``training/`` (else ``testing/``).
            Defaults to True.
        with_label (bool): Read ``label_2``; without it ``instances`` and
            ``cam_instances['CAM2']`` are empty. Defaults to True.
        classes (Sequence[str]): Class names. Defaults to
            :data:`KITTI_CLASSES`.
        listed_in (str, optional): Where the frame was listed, quoted when a
            file is missing. Defaults to None.

    Returns:
        dict: ``sample_idx``, ``images``, ``lidar_points``, ``instances`` and
        ``cam_instances``.
    """
    folder = osp.join(root_path, 'training' if training else 'testing')
    name = f'{sample_idx:06d}'
    img_shape = read_image_size(
        osp.join(folder, 'image_2', f'{name}.png'), listed_in)
    calib_path = osp.join(folder, 'calib', f'{name}.txt')
    calib = parse_calib_file(calib_path, listed_in)
    source = f'{calib_path}, P2'
    check_intrinsics(calib['P2'], source)
    check_image_fits(calib['P2'], img_shape, source)
    instances, cam_instances = [], []
    if with_label:
        annos = parse_label_file(
            osp.join(folder, 'label_2', f'{name}.txt'), classes, listed_in)
        instances = build_instances(annos, calib['P2'], classes)
        cam_instances = build_cam_instances(annos, calib['P2'], img_shape,
                                            classes)
    return dict(
        sample_idx=sample_idx,
        images=build_images_info(calib, f'{name}.png', *img_shape),
        lidar_points=build_lidar_points_info(calib, f'{name}.bin'),
        instances=instances,
        cam_instances={CAM_KEY: cam_instances})


def build_metainfo(data_list: List[dict],
                   classes: Sequence[str] = KITTI_CLASSES) -> dict:
    """Build the file-level ``metainfo`` of a v2 KITTI info file.

    Args:
        data_list (list[dict]): Frame infos of the split.
        classes (Sequence[str]): Class names. Defaults to
            :data:`KITTI_CLASSES`.

    Returns:
        dict: ``categories`` (class -> label, plus ``'DontCare': -1`` when a
        DontCare row occurs, as mmdet3d adds every ignored name it met),
        ``dataset`` ('kitti') and ``info_version`` ('1.1').
    """
    categories = {name: i for i, name in enumerate(classes)}
    if any(inst['bbox_label'] == -1 for info in data_list
           for inst in info['instances']):
        categories[DONT_CARE] = -1
    return dict(categories=categories, dataset='kitti', info_version='1.1')


def _convert_split(root_path: str, split: str, workers: int,
                   classes: Sequence[str], cache: Dict[int, dict]) -> list:
    """Convert the frames listed in ``ImageSets/{split}.txt``."""
    set_file = osp.join(root_path, 'ImageSets', f'{split}.txt')
    training = split != 'test'
    todo = [(idx, f'{set_file}:{lineno}')
            for idx, lineno in _read_imageset(set_file)
            if not (training and idx in cache)]

    def convert(item):
        return get_frame_info(
            root_path,
            item[0],
            training=training,
            with_label=training,
            classes=classes,
            listed_in=item[1])

    if workers > 0:
        with futures.ThreadPoolExecutor(workers) as executor:
            infos = list(executor.map(convert, todo))
    else:
        infos = [convert(item) for item in todo]
    if not training:
        return infos
    cache.update((info['sample_idx'], info) for info in infos)
    return [cache[idx] for idx in read_imageset_file(set_file)]


def _split_infos(root_path: str, split: str, workers: int, classes: list,
                 cache: dict) -> Optional[list]:
    """Frame infos of one split, or None (with a warning) if unavailable."""
    image_sets = osp.join(root_path, 'ImageSets')
    if osp.isfile(osp.join(image_sets, f'{split}.txt')):
        return _convert_split(root_path, split, workers, classes, cache)
    parts = ('train', 'val')
    if split == 'trainval' and all(
            osp.isfile(osp.join(image_sets, f'{p}.txt')) for p in parts):
        return sum((_convert_split(root_path, p, workers, classes, cache)
                    for p in parts), [])
    warnings.warn(f'{osp.join(image_sets, split)}.txt not found: '
                  f'skipping the {split} split')
    return None


def create_kitti_mono_infos(root_path: str,
                            out_dir: Optional[str] = None,
                            pkl_prefix: str = 'kitti',
                            workers: int = 4,
                            classes: Sequence[str] = KITTI_CLASSES,
                            splits: Sequence[str] = SPLITS) -> Dict[str, str]:
    """Write ``{pkl_prefix}_infos_{split}.pkl`` (v2) for monocular KITTI.

    Needs ``training/{image_2,calib,label_2}``, ``testing/{image_2,calib}``
    (for the test split) and ``ImageSets/*.txt``; no velodyne files.

    Args:
        root_path (str): KITTI root directory.
        out_dir (str, optional): Output directory. Defaults to ``root_path``.
        pkl_prefix (str): File name prefix. Defaults to 'kitti'.
        workers (int): Threads used to read frames; 0 reads serially.
            Defaults to 4.
        classes (Sequence[str]): Class names. Defaults to
            :data:`KITTI_CLASSES`.
        splits (Sequence[str]): Splits to write. Defaults to
            ('train', 'val', 'trainval', 'test').

    Returns:
        dict[str, str]: Split name -> path of the written pkl (skipped splits
        are absent).

    Raises:
        KittiFormatError: On a missing or malformed frame file, or when
            ``root_path`` has none of the split files.
    """
    out_dir = root_path if out_dir is None else out_dir
    os.makedirs(out_dir, exist_ok=True)
    cache, written = {}, {}
    for split in splits:
        data_list = _split_infos(root_path, split, workers, classes, cache)
        if data_list is None:
            continue
        out_file = osp.join(out_dir, f'{pkl_prefix}_infos_{split}.pkl')
        mmengine.dump(
            dict(
                metainfo=build_metainfo(data_list, classes),
                data_list=data_list), out_file)
        print(f'Kitti info {split} file ({len(data_list)} frames) is saved '
              f'to {out_file}')
        written[split] = out_file
    if not written:
        raise KittiFormatError(
            f'{root_path}: none of the split files '
            f'{", ".join(f"ImageSets/{s}.txt" for s in splits)} exists, so '
            'there is nothing to convert (KITTI\'s standard split files '
            'list the frame ids of each split)')
    return written
