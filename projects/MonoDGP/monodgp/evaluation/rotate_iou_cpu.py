# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""CPU (numba ``njit``) version of mmdet3d's rotated bird's-eye-view IoU.

mmdet3d 1.4.0 computes the BEV and 3D overlaps of its KITTI evaluation
(``mmdet3d/evaluation/functional/kitti_utils/eval.py``) with
``rotate_iou_gpu_eval`` from ``kitti_utils/rotate_iou.py``, a numba CUDA
kernel that is compiled when that module is imported.  On a machine without a
CUDA driver the import raises ``CudaSupportError`` and ``KittiMetric`` cannot
give BEV or 3D AP at all.

This module re-implements the same computation for the CPU:

* :func:`rotate_iou_cpu_eval` has the signature and the semantics of
  ``rotate_iou_gpu_eval(boxes, query_boxes, criterion=-1, device_id=0)``:
  element ``[n, k]`` relates ``boxes[n]`` to ``query_boxes[k]`` and the query
  box plays the role of the kernel's first box (criterion 0 divides by the
  query box's area, criterion 1 by the other box's area, criterion 2 returns
  the intersection area, anything else the IoU).
* The arithmetic follows the kernel operation by operation, in the
  precision in which numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``, the
  only way to run the unmodified kernel without a GPU) executes it: corners,
  polygon vertices, the edge-intersection and point-in-box tests are float32;
  ``cos``/``sin`` of the yaw, the corner sums, the vertex-angle normalisation
  and the area accumulation are float64, rounded to float32 where the kernel
  stores them in a float32 array.  The result is bit-identical to the
  simulator.  A real GPU computes ``cos``/``sin``/``sqrt`` in float32 and
  lets the compiler fuse multiply-adds, so it differs from both in the last
  float32 bits of the corner coordinates.  The kernel amplifies that: its
  edge crossings use float32 cross products of absolute coordinates, so an
  all-float32 variant of this port differs from the simulator by up to ~1e-4
  in IoU for boxes tens of metres away (usually < 1e-6), and exactly
  identical yawed boxes can flip between 0, 1/3 and 1.

``rotate_iou_selection.cpu_rotate_iou`` decides which of the two mmdet3d's
evaluation uses and puts this one in place.

Known quirks of the kernel are reproduced on purpose, for instance the IoU of
two identical yawed boxes is not always 1 (mmdet3d issues #2839 and #2910),
and the kernel's point-in-box test treats a box with a zero side as an
infinite strip.
"""
import math

import numba
import numpy as np

__all__ = ['rotate_iou_cpu_eval']

# The kernel keeps the vertices of the intersection polygon in a local array
# of 16 float32, i.e. 8 vertices.  Degenerate pairs (corners on the other
# box's border are counted by the corner test and can also count as edge
# crossings) could in principle report more (none seen in testing); on a GPU
# those writes would run past the array (undefined behaviour) and the
# simulator would raise IndexError.  Here the buffer has room for every
# candidate (4 + 4 corners and 16 edge crossings), so it stays memory-safe.
_MAX_VERTICES = 24

_JIT = dict(nogil=True, error_model='numpy', fastmath=False)


@numba.njit(**_JIT)
def _fill_corners(rboxes, corners):
    """Write the 4 corners of each rotated box as the kernel computes them.

    The corners run clockwise for a positive (clockwise, camera BEV) yaw:
    local offsets (-x/2, -y/2), (-x/2, y/2), (x/2, y/2), (x/2, -y/2), rotated
    by ``[[cos, sin], [-sin, cos]]`` and shifted by the centre.

    Args:
        rboxes (np.ndarray): Float32 boxes ``(M, 5)``: x, y, x_size, y_size,
            yaw.
        corners (np.ndarray): Float32 output ``(M, 8)``: x0, y0, ..., x3, y3.
    """
    for m in range(rboxes.shape[0]):
        yaw = np.float64(rboxes[m, 4])
        a_cos = math.cos(yaw)
        a_sin = math.sin(yaw)
        ctr_x = np.float64(rboxes[m, 0])
        ctr_y = np.float64(rboxes[m, 1])
        # -size / 2 is exact in float32 (up to underflow), as in the kernel.
        half_x = np.float64(np.float32(-rboxes[m, 2] / 2))
        half_y = np.float64(np.float32(-rboxes[m, 3] / 2))
        for c in range(4):
            off_x = half_x if c < 2 else -half_x
            off_y = half_y if (c == 0 or c == 3) else -half_y
            # float64 sums, one rounding to float32 on the store
            x_val = a_cos * off_x + a_sin * off_y + ctr_x
            y_val = -a_sin * off_x + a_cos * off_y + ctr_y
            corners[m, 2 * c] = x_val
            corners[m, 2 * c + 1] = y_val


@numba.njit(inline='always', **_JIT)
def _inside(px, py, quad):
    """Tell whether a point lies in a rectangle, border included (float32).

    Args:
        px (np.float32): Point x.
        py (np.float32): Point y.
        quad (np.ndarray): Float32 corners ``(8,)`` of the rectangle.

    Returns:
        bool: True when both projections of the point on the rectangle's
        sides through corner 0 fall within the sides.
    """
    ab_x = quad[2] - quad[0]
    ab_y = quad[3] - quad[1]
    ad_x = quad[6] - quad[0]
    ad_y = quad[7] - quad[1]
    ap_x = px - quad[0]
    ap_y = py - quad[1]
    ab_ab = ab_x * ab_x + ab_y * ab_y
    ab_ap = ab_x * ap_x + ab_y * ap_y
    ad_ad = ad_x * ad_x + ad_y * ad_y
    ad_ap = ad_x * ap_x + ad_y * ap_y
    return ab_ab >= ab_ap and ab_ap >= 0 and ad_ad >= ad_ap and ad_ap >= 0


@numba.njit(inline='always', **_JIT)
def _add_edge_crossing(quad1, quad2, i, j, verts, count):
    """Append the crossing of edge ``i`` of quad1 and edge ``j`` of quad2.

    The orientation tests and the crossing itself are float32; edges that
    touch or overlap collinearly do not count, as in the kernel.

    Args:
        quad1 (np.ndarray): Float32 corners ``(8,)`` of the first box.
        quad2 (np.ndarray): Float32 corners ``(8,)`` of the second box.
        i (int): Edge index of quad1 (corner i to corner i + 1).
        j (int): Edge index of quad2.
        verts (np.ndarray): Float32 vertex buffer ``(2 * _MAX_VERTICES,)``.
        count (int): Number of vertices already in ``verts``.

    Returns:
        int: The new number of vertices.
    """
    i2 = (i + 1) % 4
    j2 = (j + 1) % 4
    a_x = quad1[2 * i]
    a_y = quad1[2 * i + 1]
    b_x = quad1[2 * i2]
    b_y = quad1[2 * i2 + 1]
    c_x = quad2[2 * j]
    c_y = quad2[2 * j + 1]
    d_x = quad2[2 * j2]
    d_y = quad2[2 * j2 + 1]
    ba_x = b_x - a_x
    ba_y = b_y - a_y
    da_x = d_x - a_x
    ca_x = c_x - a_x
    da_y = d_y - a_y
    ca_y = c_y - a_y
    acd = da_y * ca_x > ca_y * da_x
    bcd = (d_y - b_y) * (c_x - b_x) > (c_y - b_y) * (d_x - b_x)
    if acd == bcd:
        return count
    abc = ca_y * ba_x > ba_y * ca_x
    abd = da_y * ba_x > ba_y * da_x
    if abc == abd:
        return count
    dc_x = d_x - c_x
    dc_y = d_y - c_y
    cross_ab = a_x * b_y - b_x * a_y
    cross_cd = c_x * d_y - d_x * c_y
    denom = ba_y * dc_x - ba_x * dc_y
    num_x = cross_ab * dc_x - ba_x * cross_cd
    num_y = cross_ab * dc_y - ba_y * cross_cd
    verts[2 * count] = num_x / denom
    verts[2 * count + 1] = num_y / denom
    return count + 1


@numba.njit(inline='always', **_JIT)
def _order_vertices(verts, count, keys):
    """Sort the polygon vertices by angle around their mean, in place.

    The key of a vertex is the x of its unit direction from the mean, mapped
    to ``-2 - x`` below the mean, so the keys grow monotonically with the
    angle; a stable insertion sort orders them, exactly like the kernel.

    Args:
        verts (np.ndarray): Float32 vertex buffer, ``count`` vertices.
        count (int): Number of vertices.
        keys (np.ndarray): Float32 scratch buffer ``(_MAX_VERTICES,)``.
    """
    if count <= 0:
        return
    mean_x = np.float32(0.0)
    mean_y = np.float32(0.0)
    for i in range(count):
        mean_x += verts[2 * i]
        mean_y += verts[2 * i + 1]
    mean_x = np.float32(mean_x / count)
    mean_y = np.float32(mean_y / count)
    for i in range(count):
        dir_x = verts[2 * i] - mean_x
        dir_y = verts[2 * i + 1] - mean_y
        norm = math.sqrt(np.float64(dir_x * dir_x + dir_y * dir_y))
        unit_x = np.float32(dir_x / norm)
        unit_y = np.float32(dir_y / norm)
        if unit_y < 0:
            unit_x = np.float32(-2 - np.float64(unit_x))
        keys[i] = unit_x
    for i in range(1, count):
        if keys[i - 1] > keys[i]:
            key = keys[i]
            v_x = verts[2 * i]
            v_y = verts[2 * i + 1]
            j = i
            while j > 0 and keys[j - 1] > key:
                keys[j] = keys[j - 1]
                verts[2 * j] = verts[2 * j - 2]
                verts[2 * j + 1] = verts[2 * j - 1]
                j -= 1
            keys[j] = key
            verts[2 * j] = v_x
            verts[2 * j + 1] = v_y


@numba.njit(inline='always', **_JIT)
def _half_triangle_area(verts, a, b, c):
    """Signed triangle area of vertices a, b, c (float32 cross, /2 float64).

    Args:
        verts (np.ndarray): Float32 vertex buffer.
        a (int): Index of the first vertex.
        b (int): Index of the second vertex.
        c (int): Index of the third vertex.

    Returns:
        float: Signed area (float64).
    """
    cross = ((verts[2 * a] - verts[2 * c]) *
             (verts[2 * b + 1] - verts[2 * c + 1]) -
             (verts[2 * a + 1] - verts[2 * c + 1]) *
             (verts[2 * b] - verts[2 * c]))
    return cross / 2.0


@numba.njit(**_JIT)
def _intersection_area(quad1, quad2, verts, keys):
    """Area of the intersection of two rotated rectangles (kernel ``inter``).

    Args:
        quad1 (np.ndarray): Float32 corners ``(8,)`` of the first box.
        quad2 (np.ndarray): Float32 corners ``(8,)`` of the second box.
        verts (np.ndarray): Float32 scratch ``(2 * _MAX_VERTICES,)``.
        keys (np.ndarray): Float32 scratch ``(_MAX_VERTICES,)``.

    Returns:
        float: Intersection area (float64), a fan of triangles around the
        first sorted vertex.
    """
    count = 0
    for i in range(4):
        if _inside(quad1[2 * i], quad1[2 * i + 1], quad2):
            verts[2 * count] = quad1[2 * i]
            verts[2 * count + 1] = quad1[2 * i + 1]
            count += 1
        if _inside(quad2[2 * i], quad2[2 * i + 1], quad1):
            verts[2 * count] = quad2[2 * i]
            verts[2 * count + 1] = quad2[2 * i + 1]
            count += 1
    for i in range(4):
        for j in range(4):
            count = _add_edge_crossing(quad1, quad2, i, j, verts, count)
    _order_vertices(verts, count, keys)
    total = 0.0
    for i in range(count - 2):
        total += abs(_half_triangle_area(verts, 0, i + 1, i + 2))
    return total


@numba.njit(parallel=True, **_JIT)
def _rotate_iou_matrix(boxes, query_boxes, criterion):
    """Overlap matrix ``(N, K)`` of float32 boxes, rows in parallel.

    Args:
        boxes (np.ndarray): Float32 ``(N, 5)``.
        query_boxes (np.ndarray): Float32 ``(K, 5)``.
        criterion (int): See :func:`rotate_iou_cpu_eval`.

    Returns:
        np.ndarray: Float32 ``(N, K)``.
    """
    n_boxes = boxes.shape[0]
    n_query = query_boxes.shape[0]
    out = np.zeros((n_boxes, n_query), dtype=np.float32)
    box_corners = np.empty((n_boxes, 8), dtype=np.float32)
    query_corners = np.empty((n_query, 8), dtype=np.float32)
    _fill_corners(boxes, box_corners)
    _fill_corners(query_boxes, query_corners)
    for n in numba.prange(n_boxes):
        verts = np.empty(2 * _MAX_VERTICES, dtype=np.float32)
        keys = np.empty(_MAX_VERTICES, dtype=np.float32)
        area_box = boxes[n, 2] * boxes[n, 3]
        for k in range(n_query):
            # The kernel's first box is the query box.
            inter = _intersection_area(query_corners[k], box_corners[n], verts,
                                       keys)
            area_query = query_boxes[k, 2] * query_boxes[k, 3]
            if criterion == -1:
                value = inter / ((area_query + area_box) - inter)
            elif criterion == 0:
                value = inter / area_query
            elif criterion == 1:
                value = inter / area_box
            else:
                value = inter
            out[n, k] = value
    return out


def rotate_iou_cpu_eval(boxes, query_boxes, criterion=-1, device_id=0):
    """Rotated BEV IoU on the CPU, a drop-in for ``rotate_iou_gpu_eval``.

    For BEV boxes in the camera coordinate system only: a positive yaw turns
    the box clockwise in the (x, z) plane, as in mmdet3d's kernel.

    Args:
        boxes (np.ndarray): Boxes ``(N, 5)``: centre x, centre y, x size,
            y size, yaw.  Any array-like; converted to float32.
        query_boxes (np.ndarray): Boxes ``(K, 5)``, same layout.
        criterion (int, optional): -1 for intersection over union,
            0 for intersection over the area of ``query_boxes[k]``,
            1 for intersection over the area of ``boxes[n]``, 2 (or any
            other value) for the intersection area.  Defaults to -1.
        device_id (int, optional): Ignored; kept for signature
            compatibility with the CUDA version.  Defaults to 0.

    Returns:
        np.ndarray: Float32 ``(N, K)`` overlaps, ``[n, k]`` between
        ``boxes[n]`` and ``query_boxes[k]``.
    """
    del device_id  # the CPU version has no device to pick
    boxes = np.ascontiguousarray(np.asarray(boxes), dtype=np.float32)
    query_boxes = np.ascontiguousarray(
        np.asarray(query_boxes), dtype=np.float32)
    boxes = boxes.reshape(-1, 5) if boxes.size else boxes.reshape(0, 5)
    query_boxes = (
        query_boxes.reshape(-1, 5)
        if query_boxes.size else query_boxes.reshape(0, 5))
    if boxes.shape[0] == 0 or query_boxes.shape[0] == 0:
        return np.zeros((boxes.shape[0], query_boxes.shape[0]),
                        dtype=np.float32)
    return _rotate_iou_matrix(boxes, query_boxes, int(criterion))
