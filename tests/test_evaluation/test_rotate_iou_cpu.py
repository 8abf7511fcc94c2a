# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The CPU rotated IoU gives mmdet3d's numbers, and KittiMetric BEV/3D AP on
a machine without CUDA.

1. Bitwise equality with mmdet3d's own ``rotate_iou_gpu_eval`` executed by
   numba's CUDA simulator (in a subprocess, ``NUMBA_ENABLE_CUDASIM=1``).
2. mmdet3d's GPU-only expected values of ``test_kitti_eval.py``
   (``test_do_eval``, ``test_kitti_eval``) through the CPU path.
3. ``KittiMetric(metric='bbox')`` end to end on a hand-made v2 info file.
"""
import os
import pickle
import subprocess
import sys
import textwrap
import types

import numpy as np
import pytest
import torch

from projects.MonoDGP.monodgp.evaluation import (cpu_rotate_iou,
                                                 rotate_iou_selection)
from projects.MonoDGP.monodgp.evaluation.rotate_iou_cpu import \
    rotate_iou_cpu_eval
from projects.MonoDGP.monodgp.evaluation.rotate_iou_selection import (
    ROTATE_IOU_MODULE, cuda_rotate_iou_works)

# ---------------------------------------------------------------------------
# fixtures and helpers
# ---------------------------------------------------------------------------


@pytest.fixture(scope='module')
def cpu_path():
    """Route mmdet3d's rotate_iou to the CPU version for this module.

    Forced, so the CPU code is what is tested on CUDA machines too.
    """
    with cpu_rotate_iou(force=True) as active:
        assert active
        yield


def cpu_port_in_place():
    module = sys.modules.get(ROTATE_IOU_MODULE)
    return getattr(module, 'rotate_iou_gpu_eval', None) is rotate_iou_cpu_eval


def _same(a, b):
    """Elementwise: identical float32 bits, or both NaN."""
    a = np.ascontiguousarray(a, dtype=np.float32)
    b = np.ascontiguousarray(b, dtype=np.float32)
    both_nan = np.isnan(a) & np.isnan(b)
    return (a.view(np.uint32) == b.view(np.uint32)) | both_nan


def _rand_boxes(rng, num, centre, spread):
    boxes = np.empty((num, 5))
    boxes[:, :2] = centre + rng.uniform(-spread, spread, (num, 2))
    boxes[:, 2:4] = rng.uniform(0.3, 5.0, (num, 2))
    yaw = rng.uniform(-np.pi, np.pi, num)
    special = rng.random(num) < 0.3
    yaw[special] = rng.choice(
        [0.0, np.pi / 2, -np.pi / 2, np.pi, -np.pi, 1.57, -1.57, 3.14],
        special.sum())
    boxes[:, 4] = yaw
    return boxes


def _box_set(rng, kind, centre):
    """A few boxes and query boxes in one spatial relation ``kind``."""
    num = int(rng.integers(1, 4))
    num_q = int(rng.integers(1, 4))
    boxes = _rand_boxes(rng, num, centre, 2.0)
    pick = rng.integers(0, num, num_q)
    if kind == 0:  # random, overlapping
        query = _rand_boxes(rng, num_q, boxes[0, :2], 1.5)
    elif kind == 1:  # identical (IoU quirk), some perturbed by 1 cm/1 mrad
        query = boxes[pick].copy()
        moved = rng.random(num_q) < 0.5
        query[moved] += rng.normal(0, [0.01, 0.01, 0.01, 0.01, 0.001],
                                   (moved.sum(), 5))
    elif kind == 2:  # contained: same pose, shrunk, slightly shifted
        query = boxes[pick].copy()
        query[:, 2:4] *= rng.uniform(0.2, 0.95, (num_q, 2))
        query[:, :2] += rng.uniform(-0.05, 0.05, (num_q, 2))
        query[:, 4] += rng.choice([0.0, 0.0, 0.02], num_q)
    elif kind == 3:  # touching along a box axis (exactly, or +-0.1 %)
        query = boxes[pick].copy()
        for row in range(num_q):
            yaw = query[row, 4]
            axis = int(rng.integers(0, 2))
            size = rng.uniform(0.5, 4.0)
            dist = (query[row, 2 + axis] + size) / 2 * rng.choice(
                [1.0, 1.0, 0.999, 1.001])
            if axis == 0:  # the kernel's x axis turns clockwise with yaw
                query[row, :2] += dist * np.array([np.cos(yaw), -np.sin(yaw)])
            else:
                query[row, :2] += dist * np.array([np.sin(yaw), np.cos(yaw)])
            query[row, 2 + axis] = size
    elif kind == 4:  # KITTI-like 2-decimal values plus DontCare rows
        boxes = np.round(boxes, 2)
        query = boxes[pick] + np.round(
            rng.normal(0, [0.3, 0.3, 0.2, 0.2, 0.1], (num_q, 5)), 2)
        dont_care = [[-1000., -1000., -1., -1., -10.]]
        if rng.random() < 0.5:
            query = np.concatenate([query, dont_care])
        if rng.random() < 0.5:
            boxes = np.concatenate([boxes, dont_care])
    else:  # mostly disjoint
        query = _rand_boxes(rng, num_q, centre, 25.0)
    return boxes, query


def _edge_cases():
    """Hand-made pairs: degenerate sizes, yaw wrap, nesting, identity."""
    boxes = np.array(
        [
            [0.0, 0.0, 4.0, 2.0, 0.0],
            [0.0, 0.0, 4.0, 2.0, 0.3],
            [0.0, 0.0, 4.0, 2.0, 0.3 + np.pi],  # same box, yaw + pi
            [0.0, 0.0, 4.0, 2.0, np.pi / 2],
            [1.0, 0.5, 1.0, 1.0, 0.0],  # inside box 0
            [4.0, 0.0, 4.0, 2.0, 0.0],  # shares an edge with box 0
            [0.0, 0.0, 0.0, 0.0, 0.0],  # zero size (NaN/inf quirks)
            [0.0, 0.0, 3.0, 0.0, 0.7],  # zero width
            [1e-3, -1e-3, 1e-3, 2e-3, 1.0],  # tiny
            [35.37, 12.5, 3.9, 1.6, -1.55],
            [35.37, 12.5, 3.9, 1.6, -1.55 + 2 * np.pi],  # yaw wrap
            [-1000.0, -1000.0, -1.0, -1.0, -10.0],  # DontCare
        ],
        dtype=np.float64)
    return boxes, boxes.copy()


def _sim_batches(seed, num_sets, sets_per_call=10):
    """Concatenate box sets into simulator calls (all pairs are compared).

    Sets of one call share a neighbourhood, so pairs across sets overlap
    often as well.  The criterion cycles through -1, 0, 1 and 2.
    """
    rng = np.random.default_rng(seed)
    batches = []
    edge_boxes, edge_query = _edge_cases()
    for criterion in (-1, 0, 1, 2):
        batches.append((edge_boxes, edge_query, criterion))
    for call in range(0, num_sets, sets_per_call):
        centre = np.array([rng.uniform(-30, 30), rng.uniform(2, 70)])
        parts = [
            _box_set(rng, (call + i) % 6, centre)
            for i in range(min(sets_per_call, num_sets - call))
        ]
        boxes = np.concatenate([p[0] for p in parts])
        query = np.concatenate([p[1] for p in parts])
        batches.append((boxes, query, (-1, 0, 1, 2)[len(batches) % 4]))
    return [(b.astype(np.float32), q.astype(np.float32), c)
            for b, q, c in batches]


_SIM_SCRIPT = textwrap.dedent("""
    import importlib.util, os, pickle, sys
    assert os.environ.get('NUMBA_ENABLE_CUDASIM') == '1'
    import numpy as np
    # Simulated threads raising RuntimeWarnings would insert
    # __warningregistry__ into the module globals while another thread
    # iterates over them (numba kernelapi.swapped_cuda_module race).
    np.seterr(all='ignore')
    root = importlib.util.find_spec('mmdet3d').submodule_search_locations[0]
    path = os.path.join(root, 'evaluation', 'functional', 'kitti_utils',
                        'rotate_iou.py')
    spec = importlib.util.spec_from_file_location('mmdet3d_rotate_iou', path)
    module = importlib.util.module_from_spec(spec)
    module.__warningregistry__ = {}
    spec.loader.exec_module(module)
    from numba import config
    assert config.ENABLE_CUDASIM
    with open(sys.argv[1], 'rb') as f:
        batches = pickle.load(f)
    out = [module.rotate_iou_gpu_eval(b, q, c) for b, q, c in batches]
    with open(sys.argv[2], 'wb') as f:
        pickle.dump(out, f)
""")


def _run_simulator(batches, tmp_path, timeout):
    """mmdet3d's original rotate_iou_gpu_eval under NUMBA_ENABLE_CUDASIM."""
    src, dst = tmp_path / 'batches.pkl', tmp_path / 'sim.pkl'
    with open(src, 'wb') as f:
        pickle.dump(batches, f)
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM='1')
    proc = subprocess.run(
        [sys.executable, '-c', _SIM_SCRIPT,
         str(src), str(dst)],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-4000:]
    with open(dst, 'rb') as f:
        return pickle.load(f)


def _assert_matches_simulator(batches, tmp_path, timeout):
    expected = _run_simulator(batches, tmp_path, timeout)
    num_pairs = num_overlap = 0
    for (boxes, query, criterion), ref in zip(batches, expected):
        got = rotate_iou_cpu_eval(boxes, query, criterion)
        assert got.dtype == np.float32 and got.shape == ref.shape
        same = _same(got, ref)
        num_pairs += ref.size
        num_overlap += int((np.nan_to_num(ref) != 0).sum())
        if not same.all():
            rows, cols = np.nonzero(~same)
            pytest.fail(f'criterion {criterion}: {len(rows)} of {ref.size} '
                        f'differ, e.g. box {boxes[rows[0]]} query '
                        f'{query[cols[0]]}: cpu {got[rows[0], cols[0]]!r} '
                        f'simulator {ref[rows[0], cols[0]]!r}')
    return num_pairs, num_overlap


# ---------------------------------------------------------------------------
# 1. equality with the CUDA kernel (simulator)
# ---------------------------------------------------------------------------


def test_matches_cuda_kernel_in_simulator(tmp_path):
    """300 box sets in 34 calls, 13k pairs: bitwise equal (NaN == NaN)."""
    batches = _sim_batches(seed=0, num_sets=300)
    num_pairs, num_overlap = _assert_matches_simulator(
        batches, tmp_path, timeout=300)
    assert num_pairs > 5000 and num_overlap > 1000


@pytest.mark.slow
def test_matches_cuda_kernel_in_simulator_large(tmp_path):
    """3,000 box sets, 131k pairs (about 3 minutes in the simulator)."""
    batches = _sim_batches(seed=1, num_sets=3000)
    num_pairs, _ = _assert_matches_simulator(batches, tmp_path, timeout=1800)
    assert num_pairs > 50000


# ---------------------------------------------------------------------------
# CPU function semantics
# ---------------------------------------------------------------------------


def test_criteria_on_axis_aligned_boxes():
    boxes = np.array([[0., 0., 2., 2., 0.]])  # area 4
    query = np.array([[1., 0., 2., 2., 0.], [0., 0., 4., 4., 0.]])  # 4, 16
    inter = np.array([[2., 4.]])
    np.testing.assert_allclose(
        rotate_iou_cpu_eval(boxes, query, 2), inter, rtol=1e-6)
    np.testing.assert_allclose(
        rotate_iou_cpu_eval(boxes, query),
        inter / (4 + np.array([4., 16.]) - inter),
        rtol=1e-6)
    # criterion 0 divides by the query box's area, 1 by the box's area.
    np.testing.assert_allclose(
        rotate_iou_cpu_eval(boxes, query, 0), inter / [4., 16.], rtol=1e-6)
    np.testing.assert_allclose(
        rotate_iou_cpu_eval(boxes, query, 1), inter / 4., rtol=1e-6)


def test_shapes_dtypes_and_empty_inputs():
    boxes = np.random.default_rng(0).uniform(1, 3, (3, 5))
    out = rotate_iou_cpu_eval(boxes, boxes[:2], -1, device_id=3)
    assert out.shape == (3, 2) and out.dtype == np.float32
    assert rotate_iou_cpu_eval(np.zeros((0, 5)), boxes).shape == (0, 3)
    assert rotate_iou_cpu_eval(boxes, np.zeros((0, 5))).shape == (3, 0)
    # float64 input is cast to float32 first, like the CUDA version
    np.testing.assert_array_equal(
        rotate_iou_cpu_eval(boxes, boxes),
        rotate_iou_cpu_eval(boxes.astype(np.float32), boxes))


def test_block_nests_and_restores_sys_modules(cpu_path):
    from mmdet3d.evaluation.functional.kitti_utils.rotate_iou import \
        rotate_iou_gpu_eval
    assert rotate_iou_gpu_eval is rotate_iou_cpu_eval
    stub = sys.modules[ROTATE_IOU_MODULE]
    with cpu_rotate_iou() as inner, cpu_rotate_iou(force=True) as forced:
        assert inner and forced and sys.modules[ROTATE_IOU_MODULE] is stub
    assert sys.modules[ROTATE_IOU_MODULE] is stub  # the outer block's


class _FakeKernelModule(types.ModuleType):
    """What ``import rotate_iou`` gives in the probe: a kernel that runs
    (the port's own answers), is off, or raises."""

    def __init__(self, answer):
        super().__init__(ROTATE_IOU_MODULE)
        self.answer = answer
        self.calls = 0

    def rotate_iou_gpu_eval(self, boxes, query, criterion=-1):
        self.calls += 1
        if self.answer == 'raise':
            raise RuntimeError('NvvmSupportError: libNVVM cannot be found')
        iou = rotate_iou_cpu_eval(boxes, query, criterion)
        return iou + (0.01 if self.answer == 'off' else 0.)


@pytest.fixture
def numba_sees_a_gpu(monkeypatch):
    """numba says a CUDA GPU is there; the probe's cache is cleared."""
    from numba import cuda
    monkeypatch.setattr(cuda, 'is_available', lambda: True)
    cuda_rotate_iou_works.cache_clear()
    yield monkeypatch
    cuda_rotate_iou_works.cache_clear()


@pytest.mark.parametrize('answer,kept', [('right', True), ('off', False),
                                         ('raise', False),
                                         ('import fails', False)])
def test_cuda_kernel_only_after_a_probe_call(numba_sees_a_gpu, answer,
                                             kept):
    lines = []
    numba_sees_a_gpu.setattr(rotate_iou_selection, 'print_log',
                             lambda msg, **kwargs: lines.append(msg))
    fake = None if answer == 'import fails' else _FakeKernelModule(answer)
    # None in sys.modules makes the probe's import raise ImportError
    numba_sees_a_gpu.setitem(sys.modules, ROTATE_IOU_MODULE, fake)
    with cpu_rotate_iou() as on_cpu:
        assert on_cpu is not kept
        assert cpu_port_in_place() is not kept
    assert sys.modules[ROTATE_IOU_MODULE] is fake  # put back
    if fake is not None:
        assert fake.calls == 1
    with cpu_rotate_iou() as again:  # probed once per process
        assert again is not kept
    assert fake is None or fake.calls == 1
    assert len(lines) == (0 if kept else 1), lines
    if not kept:
        assert 'KITTI BEV/3D IoU: the CPU port' in lines[0]
        assert 'kernel' in lines[0] or 'ImportError' in lines[0]


def test_no_gpu_means_the_port_without_a_probe(monkeypatch):
    from numba import cuda
    monkeypatch.setattr(cuda, 'is_available', lambda: False)
    fake = _FakeKernelModule('right')
    monkeypatch.setitem(sys.modules, ROTATE_IOU_MODULE, fake)
    cuda_rotate_iou_works.cache_clear()
    try:
        with cpu_rotate_iou() as on_cpu:
            assert on_cpu and cpu_port_in_place()
    finally:
        cuda_rotate_iou_works.cache_clear()
    assert fake.calls == 0 and sys.modules[ROTATE_IOU_MODULE] is fake


# ---------------------------------------------------------------------------
# 2. mmdet3d's expected values (tests/test_evaluation/test_functional/
#    test_kitti_eval.py, GPU-only upstream)
# ---------------------------------------------------------------------------


def _upstream_annos():
    gt_anno = dict(
        name=np.array([
            'Pedestrian', 'Cyclist', 'Car', 'Car', 'Car', 'DontCare',
            'DontCare'
        ]),
        truncated=np.array([0., 0., 0., -1., -1., -1., -1.]),
        occluded=np.array([0, 0, 3, -1, -1, -1, -1]),
        alpha=np.array([-1.57, 1.85, -1.65, -10., -10., -10., -10.]),
        bbox=np.array([[674.9179, 165.48549, 693.23694, 193.42134],
                       [676.21954, 165.70988, 691.63745, 193.83748],
                       [389.4093, 182.48041, 421.49072, 202.13422],
                       [232.0577, 186.16724, 301.94623, 217.4024],
                       [758.6537, 172.98509, 816.32434, 212.76743],
                       [532.37, 176.35, 542.68, 185.27],
                       [559.62, 175.83, 575.4, 183.15]]),
        dimensions=np.array(
            [[12.34, 2.85, 2.63], [3.69, 1.67, 1.87], [2.02, 1.86, 0.6]] +
            [[-1., -1., -1.]] * 4),
        location=np.array([[4.700e-01, 1.490e+00, 6.944e+01],
                           [-1.653e+01, 2.390e+00, 5.849e+01],
                           [4.590e+00, 1.320e+00, 4.584e+01],
                           [-1.000e+03, -1.000e+03, -1.000e+03],
                           [-1.000e+03, -1.000e+03, -1.000e+03],
                           [-1.000e+03, -1.000e+03, -1.000e+03],
                           [-1.000e+03, -1.000e+03, -1.000e+03]]),
        rotation_y=[-1.56, 1.57, -1.55, -10., -10., -10., -10.])
    dt_anno = dict(
        name=np.array(['Pedestrian', 'Cyclist', 'Car', 'Car', 'Car']),
        truncated=np.array([0., 0., 0., 0., 0.]),
        occluded=np.array([0, 0, 0, 0, 0]),
        alpha=np.array([1.0744612, 1.2775835, 1.82563, 2.1145396, -1.7676563]),
        dimensions=np.array([[1.4441837, 1.7450154, 0.53160036],
                             [1.6501029, 1.7540325, 0.5162356],
                             [3.9313498, 1.4899347, 1.5655756],
                             [4.0111866, 1.5350999, 1.585221],
                             [3.7337692, 1.5117968, 1.5515774]]),
        location=np.array([[4.6671643, 1.285098, 45.836895],
                           [4.658241, 1.3088846, 45.85148],
                           [-16.598526, 2.298814, 58.618088],
                           [-18.629122, 2.2990575, 39.305355],
                           [7.0964046, 1.5178275, 29.32426]]),
        rotation_y=np.array(
            [1.174933, 1.3778262, 1.550529, 1.6742425, -1.5330327]),
        bbox=np.array([[674.9179, 165.48549, 693.23694, 193.42134],
                       [676.21954, 165.70988, 691.63745, 193.83748],
                       [389.4093, 182.48041, 421.49072, 202.13422],
                       [232.0577, 186.16724, 301.94623, 217.4024],
                       [758.6537, 172.98509, 816.32434, 212.76743]]),
        score=np.array(
            [0.18151495, 0.57920843, 0.27795696, 0.23100418, 0.21541929]))
    return gt_anno, dt_anno


def test_upstream_do_eval(cpu_path):
    from mmdet3d.evaluation import do_eval
    gt_anno, dt_anno = _upstream_annos()
    min_overlaps = np.array([[[0.5, 0.5, 0.7], [0.5, 0.5, 0.7],
                              [0.5, 0.5, 0.7]],
                             [[0.5, 0.5, 0.7], [0.25, 0.25, 0.5],
                              [0.25, 0.25, 0.5]]])
    (ap11_bbox, ap11_bev, ap11_3d, ap11_aos, ap40_bbox, ap40_bev, ap40_3d,
     ap40_aos) = do_eval([gt_anno], [dt_anno], [1, 2, 0], min_overlaps,
                         ['bbox', 'bev', '3d', 'aos'])
    tenth = 9.09090909
    zeros = np.zeros((3, 3, 2))
    expected_ap11_bbox = np.array(
        [[[0., 0.], [tenth, tenth], [tenth, tenth]]] * 3)
    expected_ap40_bbox = np.array([[[0., 0.], [0., 0.], [0., 0.]],
                                   [[0., 0.], [0., 0.], [0., 0.]],
                                   [[0., 0.], [2.5, 2.5], [2.5, 2.5]]])
    expected_ap11_aos = np.array([[[0., 0.], [0.55020816, 0.55020816],
                                   [0.55020816, 0.55020816]],
                                  [[0., 0.], [8.36633862, 8.36633862],
                                   [8.36633862, 8.36633862]],
                                  [[0., 0.], [8.63476893, 8.63476893],
                                   [8.63476893, 8.63476893]]])
    expected_ap40_aos = np.array([[[0., 0.], [0., 0.], [0., 0.]],
                                  [[0., 0.], [0., 0.], [0., 0.]],
                                  [[0., 0.], [1.58140643, 1.58140643],
                                   [1.58140643, 1.58140643]]])
    assert np.allclose(ap11_bbox, expected_ap11_bbox)
    assert np.allclose(ap11_bev, zeros)
    assert np.allclose(ap11_3d, zeros)
    assert np.allclose(ap11_aos, expected_ap11_aos)
    assert np.allclose(ap40_bbox, expected_ap40_bbox)
    assert np.allclose(ap40_bev, zeros)
    assert np.allclose(ap40_3d, zeros)
    assert np.allclose(ap40_aos, expected_ap40_aos)
    assert cpu_port_in_place()


def test_upstream_kitti_eval(cpu_path):
    from mmdet3d.evaluation import kitti_eval
    gt_anno, dt_anno = _upstream_annos()
    _, ret_dict = kitti_eval([gt_anno], [dt_anno], [1, 2, 0])
    assert np.isclose(ret_dict['KITTI/Overall_2D_AP11_moderate'],
                      9.090909090909092)
    assert np.isclose(ret_dict['KITTI/Overall_2D_AP11_hard'],
                      9.090909090909092)
    assert np.isclose(ret_dict['KITTI/Overall_2D_AP40_moderate'],
                      0.8333333333333334)
    assert np.isclose(ret_dict['KITTI/Overall_2D_AP40_hard'],
                      0.8333333333333334)
    # the BEV/3D entries exist (they need rotate_iou) and are 0 here
    for key in ('Overall_3D_AP40_moderate', 'Overall_BEV_AP40_moderate',
                'Car_3D_AP11_easy_strict', 'Cyclist_BEV_AP40_hard_loose'):
        assert ret_dict[f'KITTI/{key}'] == 0


# ---------------------------------------------------------------------------
# 3. KittiMetric end to end on CPU
# ---------------------------------------------------------------------------

_P2 = np.array([[721.5377, 0., 609.5593, 44.85728],
                [0., 721.5377, 172.854, 0.2163791], [0., 0., 1., 0.002745884],
                [0., 0., 0., 1.]])
_LIDAR2CAM = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, -0.08],
                       [1.0, 0.0, 0.0, -0.27], [0.0, 0.0, 0.0, 1.0]])
_IMG_H, _IMG_W = 375, 1242
_CLASSES = ['Pedestrian', 'Cyclist', 'Car']
_CATEGORIES = {
    'Pedestrian': 0,
    'Cyclist': 1,
    'Car': 2,
    'Van': 3,
    'Truck': 4,
    'Person_sitting': 5,
    'Tram': 6,
    'Misc': 7,
    'DontCare': -1
}


def _projected_bbox(boxes_3d):
    """2D boxes exactly as KittiMetric derives them from 3D boxes."""
    from mmdet3d.structures import CameraInstance3DBoxes, points_cam2img
    boxes = CameraInstance3DBoxes(torch.tensor(boxes_3d, dtype=torch.float32))
    p2 = boxes.tensor.new_tensor(_P2.astype(np.float32))
    corners = points_cam2img(boxes.corners, p2)
    bbox = torch.cat([corners.min(1)[0], corners.max(1)[0]], 1).numpy()
    bbox[:, 2:] = np.minimum(bbox[:, 2:], [_IMG_W, _IMG_H])
    bbox[:, :2] = np.maximum(bbox[:, :2], [0, 0])
    return bbox.astype(np.float64)


def _kitti_scene(num_frames=8):
    """Per frame 6 non-overlapping Cars (bottom centre, cam frame), all easy:
    unoccluded, untruncated, >= 40 px high.  48 Cars >= 41, so perfect
    detections give exactly 100 AP11 and AP40."""
    yaws = [-2.9, -1.6, -0.7, 0.0, 0.4, 1.2, 1.57, 2.5, 3.0, -1.2, 0.9]
    frames = []
    for frame in range(num_frames):
        cars = []
        for slot, (x, z) in enumerate([(-6.0, 12.0), (0.0, 12.0), (6.0, 12.0),
                                       (-6.5, 21.0), (0.5, 21.0),
                                       (6.5, 21.0)]):
            ry = yaws[(frame * 6 + slot) % len(yaws)]
            cars.append([
                x + 0.1 * frame, 1.65 + 0.02 * slot, z + 0.2 * frame,
                3.9 + 0.05 * slot, 1.55, 1.65, ry
            ])
        frames.append(np.array(cars))
    return frames


def _write_info_pkl(path, frames):
    import mmengine
    data_list = []
    for idx, cars in enumerate(frames):
        bboxes = _projected_bbox(cars)
        instances = []
        for i, (box3d, bbox) in enumerate(zip(cars, bboxes)):
            x, _, z = box3d[:3]
            instances.append(
                dict(
                    bbox=bbox.tolist(),
                    bbox_label=2,
                    bbox_3d=box3d.tolist(),
                    bbox_label_3d=2,
                    depth=float(z),
                    center_2d=[0.0, 0.0],
                    num_lidar_pts=100,
                    difficulty=0,
                    truncated=0.0,
                    occluded=0,
                    alpha=float(-np.arctan2(x, z) + box3d[6]),
                    score=0.0,
                    index=i,
                    group_id=i))
        instances.append(  # DontCare region, away from the cars
            dict(
                bbox=[0.0, 0.0, 30.0, 20.0],
                bbox_label=-1,
                bbox_3d=[-1000.0, -1000.0, -1000.0, -1.0, -1.0, -1.0, -10.0],
                bbox_label_3d=-1,
                depth=-1000.0,
                center_2d=[-1.0, -1.0],
                num_lidar_pts=0,
                difficulty=-1,
                truncated=-1.0,
                occluded=-1,
                alpha=-10.0,
                score=0.0,
                index=-1,
                group_id=len(cars)))
        cams = {
            f'CAM{c}':
            dict(cam2img=_P2.tolist(), lidar2img=(_P2 @ _LIDAR2CAM).tolist())
            for c in range(4)
        }
        cams['CAM2'].update(
            img_path=f'{idx:06d}.png',
            height=_IMG_H,
            width=_IMG_W,
            lidar2cam=_LIDAR2CAM.tolist())
        cams['R0_rect'] = np.eye(4).tolist()
        data_list.append(
            dict(
                sample_idx=idx,
                images=cams,
                lidar_points=dict(
                    num_pts_feats=4,
                    lidar_path=f'{idx:06d}.bin',
                    Tr_velo_to_cam=_LIDAR2CAM.tolist(),
                    Tr_imu_to_velo=np.eye(4).tolist()),
                instances=instances,
                cam_instances=dict(CAM2=[])))
    mmengine.dump(
        dict(
            metainfo=dict(
                categories=_CATEGORIES, dataset='kitti', info_version='1.1'),
            data_list=data_list), str(path))


def test_kitti_metric_end_to_end_on_cpu(cpu_path, tmp_path):
    from mmengine.structures import InstanceData

    from mmdet3d.evaluation.metrics import KittiMetric
    from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample

    frames = _kitti_scene()
    ann_file = tmp_path / 'kitti_infos_val.pkl'
    _write_info_pkl(ann_file, frames)

    # GT moved by ~1 cm and 1 mrad: exactly identical yawed boxes hit the
    # kernel's degenerate self-IoU (0 or 1/3, mmdet3d #2839/#2910).
    rng = np.random.default_rng(0)
    preds = [
        cars + rng.choice([-1, 1], cars.shape) *
        np.array([0.01, 0.01, 0.01, 0.0, 0.0, 0.0, 0.001]) for cars in frames
    ]
    for cars, pred in zip(frames, preds):  # precondition of the 100s
        bev = [0, 2, 3, 5, 6]
        iou = rotate_iou_cpu_eval(pred[:, bev], cars[:, bev])
        assert (np.diag(iou) > 0.9).all()
        assert (iou - np.diag(np.diag(iou)) == 0).all()

    metric = KittiMetric(ann_file=str(ann_file), metric='bbox')
    metric.dataset_meta = dict(classes=_CLASSES)
    samples = []
    for idx, pred in enumerate(preds):
        sample = Det3DDataSample()
        sample.set_metainfo(dict(sample_idx=idx))
        inst = InstanceData()
        inst.bboxes_3d = CameraInstance3DBoxes(
            torch.tensor(pred, dtype=torch.float32))
        inst.scores_3d = torch.linspace(0.9, 0.5, len(pred))
        inst.labels_3d = torch.full((len(pred), ), 2, dtype=torch.long)
        sample.pred_instances_3d = inst
        sample.pred_instances = InstanceData()
        samples.append(sample.to_dict())
    metric.process({}, samples)
    results = metric.evaluate(len(samples))

    prefix = 'Kitti metric/pred_instances_3d/KITTI/'
    for kind in ('3D', 'BEV', '2D'):
        for ap in ('AP11', 'AP40'):
            for level in ('easy', 'moderate', 'hard'):
                for rule in ('strict', 'loose'):
                    assert results[
                        f'{prefix}Car_{kind}_{ap}_{level}_{rule}'] == 100.0
                    for other in ('Pedestrian', 'Cyclist'):
                        assert results[
                            f'{prefix}{other}_{kind}_{ap}_{level}_{rule}'] \
                            == 0.0
                # class mean of the strict values, rounded to 4 decimals
                assert results[f'{prefix}Overall_{kind}_{ap}_{level}'] == \
                    33.3333
    assert cpu_port_in_place()
