# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""3D IoU of upright Waymo boxes, as the official ``iou.cc`` computes it.

Boxes are (cx, cy, cz, l, w, h, heading), gravity centre. The IoU is the
exact BEV intersection of the rotated rectangles (shapely 2, convex
polygon clipping) times the height overlap, over the union volume, in
float64; as the official ``ComputeIoU3d`` it is 0 when a box has a side of
at most ``MIN_BOX_DIM`` or at least ``MAX_BOX_DIM``, or when the union is
at most ``MIN_UNION``, and it is clamped to [0, 1].
"""
import numpy as np
import shapely

__all__ = [
    'bev_corners', 'bev_intersection', 'paired_iou_3d', 'boxes_iou_3d',
    'circles_overlap', 'CX', 'CY', 'CZ', 'LEN', 'WID', 'HGT', 'HEADING'
]

#: Layout of a Waymo box.
CX, CY, CZ, LEN, WID, HGT, HEADING = range(7)
#: ``kMinBoxDim`` / ``kMaxBoxDim`` (m): boxes outside have IoU 0.
MIN_BOX_DIM = 1e-2
MAX_BOX_DIM = 1e6
#: ``kEpsilon``: a union volume at most this gives IoU 0.
MIN_UNION = 1e-6


def _as_boxes(boxes: np.ndarray) -> np.ndarray:
    """(N, 7) float64 view of Waymo boxes."""
    return np.asarray(boxes, np.float64).reshape(-1, 7)


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """BEV corners (counter-clockwise) of Waymo boxes.

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes (heading CCW from +x).

    Returns:
        np.ndarray: (N, 4, 2) corners.
    """
    boxes = _as_boxes(boxes)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], np.float64) / 2
    local = half[None] * boxes[:, None, [LEN, WID]]
    cos, sin = np.cos(boxes[:, HEADING]), np.sin(boxes[:, HEADING])
    rot = np.stack([np.stack([cos, -sin], -1),
                    np.stack([sin, cos], -1)], -2)  # (N, 2, 2)
    return np.einsum('nij,nkj->nki', rot, local) + boxes[:, None, [CX, CY]]


def circles_overlap(boxes: np.ndarray, query_boxes: np.ndarray) -> np.ndarray:
    """Whether the BEV circumcircles of paired boxes overlap.

    A pair whose circles do not overlap has no BEV intersection.

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (N, 7) Waymo boxes, paired with
            ``boxes`` (or broadcastable, e.g. (N, 1, 7) and (1, K, 7)).

    Returns:
        np.ndarray: bool, the broadcast pair shape.
    """
    boxes, query_boxes = np.asarray(boxes), np.asarray(query_boxes)
    radius = np.hypot(boxes[..., LEN], boxes[..., WID]) / 2
    query_radius = np.hypot(query_boxes[..., LEN], query_boxes[..., WID]) / 2
    dist = np.hypot(boxes[..., CX] - query_boxes[..., CX],
                    boxes[..., CY] - query_boxes[..., CY])
    return dist < radius + query_radius


def _paired_bev_intersection(boxes: np.ndarray,
                             query_boxes: np.ndarray) -> np.ndarray:
    """(N, ) BEV intersection areas of paired boxes (shapely)."""
    out = np.zeros(len(boxes))
    rows = np.flatnonzero(circles_overlap(boxes, query_boxes))
    if len(rows):
        polys = shapely.polygons(bev_corners(boxes[rows]))
        query_polys = shapely.polygons(bev_corners(query_boxes[rows]))
        out[rows] = shapely.area(shapely.intersection(polys, query_polys))
    return out


def _all_pairs(paired_fn, boxes: np.ndarray,
               query_boxes: np.ndarray) -> np.ndarray:
    """(N, K) values of ``paired_fn`` on the pairs whose circles overlap."""
    boxes, query_boxes = _as_boxes(boxes), _as_boxes(query_boxes)
    out = np.zeros((len(boxes), len(query_boxes)))
    rows, cols = np.nonzero(
        circles_overlap(boxes[:, None], query_boxes[None]))
    out[rows, cols] = paired_fn(boxes[rows], query_boxes[cols])
    return out


def bev_intersection(boxes: np.ndarray,
                     query_boxes: np.ndarray) -> np.ndarray:
    """Exact BEV intersection areas of rotated rectangles.

    Convex-polygon intersection (shapely 2, vectorised over the pairs
    whose circumscribed circles overlap); exact also for degenerate cases
    (identical or edge-sharing boxes), where the KITTI rotated-IoU kernel
    (``rotate_iou_cpu``) may return 0 (mmdet3d #2839 / #2910).

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (K, 7) Waymo boxes.

    Returns:
        np.ndarray: (N, K) areas.
    """
    return _all_pairs(_paired_bev_intersection, boxes, query_boxes)


def paired_iou_3d(boxes: np.ndarray, query_boxes: np.ndarray) -> np.ndarray:
    """3D IoU of paired upright boxes (module doc).

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (N, 7) Waymo boxes, paired row by row.

    Returns:
        np.ndarray: (N, ) float64 IoUs in [0, 1].
    """
    boxes, query_boxes = _as_boxes(boxes), _as_boxes(query_boxes)
    dims = np.concatenate([boxes[:, LEN:HEADING], query_boxes[:, LEN:HEADING]],
                          axis=1)
    top = np.minimum(boxes[:, CZ] + boxes[:, HGT] * 0.5,
                     query_boxes[:, CZ] + query_boxes[:, HGT] * 0.5)
    bottom = np.maximum(boxes[:, CZ] - boxes[:, HGT] * 0.5,
                        query_boxes[:, CZ] - query_boxes[:, HGT] * 0.5)
    valid = ((dims > MIN_BOX_DIM).all(1) & (dims < MAX_BOX_DIM).all(1) &
             (top >= bottom))
    inter = np.zeros(len(boxes))
    rows = np.flatnonzero(valid)
    inter[rows] = _paired_bev_intersection(
        boxes[rows], query_boxes[rows]) * (top[rows] - bottom[rows])
    vol = boxes[:, LEN] * boxes[:, WID] * boxes[:, HGT]
    query_vol = query_boxes[:, LEN] * query_boxes[:, WID] * query_boxes[:, HGT]
    union = vol + query_vol - inter
    iou = np.divide(inter, union, out=np.zeros(len(boxes)),
                    where=valid & (union > MIN_UNION))
    return np.clip(iou, 0.0, 1.0)


def boxes_iou_3d(boxes: np.ndarray, query_boxes: np.ndarray) -> np.ndarray:
    """3D IoU of every box with every query box (module doc).

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (K, 7) Waymo boxes.

    Returns:
        np.ndarray: (N, K) IoUs.
    """
    return _all_pairs(paired_iou_3d, boxes, query_boxes)
