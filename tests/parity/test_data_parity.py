# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Parity "data": the official ``KITTI_Dataset.__getitem__`` against the
plugin's train pipeline, field by field.

Input: the real KITTI frame 000007 (mmdet3d's test data, its palette PNG
stored as the RGB PNG a KITTI frame is) and two frames made from it with
the same camera: 000008, the mirrored image with other labels (the Mixup3D
partner), 000009, the same image with edge-case labels (near objects at
the image edge, each filter's bounds) and 000010, the rows of 000007
without its one trained car (a frame without targets, which the official
code trains on) and 000011, with 51 label rows (the official code reads
50). Both sides read the same
``ImageSets/train.txt`` and ``training/{image_2,calib,label_2}``; the
plugin's infos are made by its mmdet3d-equal converter.

Cases: augmentation off (official yaml with aug_pd False and the three
probabilities 0; the plugin's config pipeline without the photometric
step and with the three probabilities 0), then the default configs of
both sides with every random draw forced to the same raw value on both
sides (``official/scripted_random.py`` at each call site): flip, crop /
scale / shift (with clipped draws), Mixup3D with a given partner, the
photometric distortion with the same parameters (both branch orders,
channel permutations, values out of uint8 range), and all at once.

Compared: every target field the official ``Trainer.prepare_targets``
hands to the loss (the ``mask_2d`` slots) against the plugin's packed
sample encoded by ``MonoDGPHead.get_targets``, which label rows are kept
on each side, the region mask, the intrinsics and image size the model
reads, and the network input after normalisation (the plugin's data
preprocessor: BGR -> RGB, mean / std in 0..255; official: RGB / 255,
mean / std).
"""
import importlib.util
import json
import os.path as osp
from contextlib import ExitStack
from unittest import mock

import cv2
import mmcv.transforms.processing as mmcv_processing
import numpy as np
import pytest
from mmdet3d.registry import MODELS

from model_utils import KITTI_000007 as FRAME
from model_utils import config_train_dataset
import projects.MonoDGP.monodgp.datasets.transforms.affine_resize as affine
import projects.MonoDGP.monodgp.datasets.transforms.mixup3d as mixup3d
import projects.MonoDGP.monodgp.datasets.transforms.photometric as photometric
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos

pytestmark = pytest.mark.slow

REPO = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
SCRIPTED = osp.join(REPO, 'tests', 'parity', 'official', 'scripted_random.py')
#: The official class ids (``cls2id``); the plugin's are mmdet3d's order.
OFFICIAL_CLASSES = ('Pedestrian', 'Car', 'Cyclist')
MAIN, PARTNER, EDGE, EMPTY, CROWDED = 7, 8, 9, 10, 11
#: ImageSets/train.txt, in this order
FRAME_IDS = (MAIN, PARTNER, EDGE, EMPTY, CROWDED)

#: label_2 of 000008 (the partner): what each row exercises.
PARTNER_LABELS = [
    # z > 65: kept, partner objects skip the far cut
    'Car 0.00 0 0.20 600.00 170.00 625.00 196.00 1.49 1.59 3.80 0.17 1.73 '
    '70.00 0.22',
    # z < 2: dropped
    'Car 0.00 0 0.00 350.00 220.00 800.00 374.00 1.51 1.67 4.00 0.50 1.50 '
    '1.50 0.40',
    'Car 0.10 0 -2.50 300.00 170.00 400.00 240.00 1.53 1.65 3.90 -5.46 1.43 '
    '15.00 -2.85',
    # occlusion 3: KITTI level UnKnown, dropped
    'Car 0.00 3 1.20 900.00 175.00 980.00 230.00 1.54 1.70 4.40 6.00 1.60 '
    '16.00 1.55',
    # not in the writelist
    'Cyclist 0.00 0 -1.00 500.00 160.00 540.00 230.00 1.70 0.55 1.80 -2.00 '
    '1.70 12.00 -1.20',
    # 5 m, right image edge: the two projections differ by 0.63 px
    'Car 0.30 1 0.90 1080.00 220.00 1241.00 374.00 1.60 1.66 4.15 3.68 1.68 '
    '5.00 1.25',
    'DontCare -1 -1 -10 100.00 150.00 150.00 180.00 -1 -1 -1 -1000 -1000 '
    '-1000 -10',
]
#: label_2 of 000009 (edge cases of the main frame's filters).
EDGE_LABELS = [
    # 4 m, right image edge: the two projections differ by 0.80 px
    'Car 0.30 1 -1.20 1090.00 228.00 1241.00 374.00 1.50 1.62 3.95 2.99 1.45 '
    '4.00 -0.60',
    # z > 65: dropped (main frame)
    'Car 0.00 0 1.40 650.00 170.00 675.00 196.00 1.52 1.60 3.70 5.03 1.74 '
    '70.00 1.47',
    # z < 2: dropped
    'Car 0.00 0 0.10 300.00 200.00 700.00 374.00 1.50 1.70 4.20 -1.00 1.50 '
    '1.80 0.00',
    # truncation 0.6: UnKnown
    'Car 0.60 0 -2.00 0.00 180.00 100.00 300.00 1.56 1.66 4.10 -7.00 1.60 '
    '10.00 -2.60',
    # occlusion 3: UnKnown
    'Car 0.00 3 0.50 800.00 170.00 900.00 240.00 1.58 1.64 3.60 4.00 1.60 '
    '15.00 0.75',
    # y2 - y1 + 1 = 24 px: UnKnown
    'Car 0.00 0 2.00 400.00 180.00 440.00 203.00 1.46 1.58 3.50 -6.50 1.60 '
    '30.50 1.80',
    # 25 px: kept (inclusive bound)
    'Car 0.00 0 -0.90 450.00 180.00 490.00 204.00 1.48 1.63 3.85 -5.86 1.54 '
    '30.00 -1.10',
    # projected centre right of its box: dropped, paints the region mask
    'Car 0.00 0 3.00 700.00 150.00 760.00 200.00 1.45 1.68 4.30 5.22 1.20 '
    '20.00 3.10',
    # left edge: off the input under a right shift (region-mask slices)
    'Car 0.20 0 -1.50 0.00 190.00 120.00 260.00 1.55 1.61 3.75 -9.20 1.64 '
    '12.00 -2.20',
    # projected centre past the image edge: dropped, paints the mask
    'Car 0.40 1 1.00 1150.00 200.00 1241.00 300.00 1.57 1.69 4.00 7.15 1.64 '
    '8.00 1.90',
    # z = 2: kept (inclusive); the projections differ by 0.87 px
    'Car 0.00 0 0.00 400.00 250.00 860.00 374.00 1.42 1.72 3.40 0.00 1.15 '
    '2.00 -0.30',
    'Pedestrian 0.00 0 0.30 850.00 160.00 880.00 240.00 1.75 0.60 0.80 5.50 '
    '1.70 14.00 0.20',
    # not a class of the dataset
    'Van 0.00 0 1.60 200.00 170.00 280.00 230.00 2.10 1.90 4.60 -9.00 1.70 '
    '18.00 1.00',
    'DontCare -1 -1 -10 1000.00 150.00 1050.00 180.00 -1 -1 -1 -1000 -1000 '
    '-1000 -10',
]

#: label_2 of 000010: the rows of 000007 without its one trained car (the
#: other two are under 25 px tall, then a Cyclist and two DontCare): a
#: frame without targets.
EMPTY_ROWS = slice(1, None)


def crowded_labels(real):
    """label_2 of 000011: 000007's car, 49 DontCare rows, then a car that
    would be kept (the 25 px car of 000009) as the 51st row, which the
    official code does not read (it has 50 target slots)."""
    return [real[0]] + [real[-1]] * 49 + [EDGE_LABELS[6]]


#: The photometric draws that change nothing but the official float32 HSV
#: round trip and uint8 cast: every coin 0 (brightness, order, saturation,
#: hue, contrast, channel permutation).
PD_IDLE = dict(randint=[0] * 6, uniform=[])
#: Contrast first, every step fires, brightness + contrast push values past
#: 255 (cast without clipping), permutation (2, 1, 0).
PD_CONTRAST_FIRST = dict(randint=[1, 1, 1, 1, 1, 1, 5],
                         uniform=[30.0, 1.45, 1.4, 15.0])
#: Contrast last, values below 0, hue wrapped, permutation (1, 0, 2).
PD_CONTRAST_LAST = dict(randint=[1, 0, 1, 1, 1, 1, 2],
                        uniform=[-25.0, 0.6, -17.0, 0.55])


def case(name, frame, mix=0.9, flip=0.9, crop=0.9, crop_randn=(),
         partner=None, pd=PD_IDLE):
    """A forced case: the raw draws of each random decision.

    ``mix``, ``flip``, ``crop``: the uniform draws compared with the
    probabilities (0.5 on both sides); ``crop_randn``: the three normal
    draws (scale, shift x, shift y); ``partner``: the partner's frame id;
    ``pd``: the photometric draws (the same on both sides).
    """
    assert (mix < 0.5) == (partner is not None)
    assert (crop < 0.5) == bool(crop_randn)
    return dict(name=name, frame=frame, mix=mix, flip=flip, crop=crop,
                crop_randn=list(crop_randn), partner=partner, pd=pd)


CASES = [
    dict(name='off_000007', frame=MAIN, off=True),
    dict(name='off_000009', frame=EDGE, off=True),
    dict(name='off_000010_no_targets', frame=EMPTY, off=True),
    dict(name='off_000011_51_rows', frame=CROWDED, off=True),
    case('flip_000007', MAIN, flip=0.2),
    case('flip_000009', EDGE, flip=0.2),
    case('crop_000007', MAIN, crop=0.3, crop_randn=(0.7, -0.9, 0.4)),
    # clipped draws: scale 0.95, shift +0.1 W (box 8 leaves the input)
    case('crop_clipped_000009', EDGE, crop=0.3, crop_randn=(-1.2, 2.5, 0.3)),
    case('mixup_000007', MAIN, mix=0.1, partner=PARTNER),
    case('mixup_flip_crop_000009', EDGE, mix=0.4, flip=0.3, crop=0.1,
         crop_randn=(0.5, -1.0, -0.6), partner=PARTNER),
    case('photometric_contrast_first', MAIN, pd=PD_CONTRAST_FIRST),
    case('photometric_contrast_last', EDGE, pd=PD_CONTRAST_LAST),
    case('all_000009', EDGE, mix=0.2, flip=0.1, crop=0.2,
         crop_randn=(-0.3, 1.1, 0.8), partner=PARTNER,
         pd=PD_CONTRAST_FIRST),
]
#: Official cfg overrides of the "augmentation off" cases.
OFFICIAL_OFF = dict(aug_pd=False, random_flip=0.0, random_crop=0.0,
                    random_mixup3d=0.0)


def official_case(spec):
    """The case as ``official/data_targets.py`` reads it."""
    out = dict(name=spec['name'], index=FRAME_IDS.index(spec['frame']))
    if spec.get('off'):
        return dict(out, cfg=OFFICIAL_OFF)
    # official order: mixup flag, photometric, flip, crop flag, the three
    # normals, then the partner (np.random.choice over the frame ids)
    dataset = dict(random=[spec['mix'], spec['flip'], spec['crop']],
                   randn=spec['crop_randn'])
    if spec['partner'] is not None:
        dataset['choice'] = [FRAME_IDS.index(spec['partner'])]
        out['partner_frame'] = spec['partner']
    return dict(out, draws=dict(dataset=dataset, pd=spec['pd']))


def plugin_draws(spec):
    """(module, script) of each plugin call site for a forced case."""
    mix = dict(rand=[spec['mix']])
    if spec['partner'] is not None:
        mix['randint'] = [FRAME_IDS.index(spec['partner'])]
    return [(photometric, spec['pd']),
            (mmcv_processing, dict(choice=[spec['flip']])),  # the flip
            (mixup3d, mix),
            (affine, dict(random=[spec['crop']], randn=spec['crop_randn']))]


def load_scripted():
    """``official/scripted_random.py`` as a module (numpy only)."""
    module_spec = importlib.util.spec_from_file_location(
        'monodgp_scripted_random', SCRIPTED)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module


def parse_labels(lines):
    """(N, 5) float64 (y, z, l, h, w) of the label rows (KITTI h w l)."""
    rows = []
    for line in lines:
        f = [float(v) for v in line.split()[8:14]]
        h, w, length, _, y, z = f
        rows.append((y, z, length, h, w))
    return np.array(rows)


def write_root(root):
    """KITTI root with frames 000007 to 000011 and the plugin's infos."""
    img = cv2.imread(osp.join(FRAME, 'training', 'image_2', '000007.png'))
    images = {MAIN: img, PARTNER: img[:, ::-1], EDGE: img, EMPTY: img,
              CROWDED: img}
    with open(osp.join(FRAME, 'training', 'label_2', '000007.txt')) as f:
        real = f.read().splitlines()
    labels = {MAIN: real, PARTNER: PARTNER_LABELS, EDGE: EDGE_LABELS,
              EMPTY: real[EMPTY_ROWS], CROWDED: crowded_labels(real)}
    with open(osp.join(FRAME, 'training', 'calib', '000007.txt')) as f:
        calib = f.read()
    for sub in ('image_2', 'label_2', 'calib'):
        (root / 'training' / sub).mkdir(parents=True)
    (root / 'ImageSets').mkdir()
    for frame in FRAME_IDS:
        name = '%06d' % frame
        assert cv2.imwrite(
            str(root / 'training' / 'image_2' / f'{name}.png'),
            np.ascontiguousarray(images[frame]))
        (root / 'training' / 'label_2' / f'{name}.txt').write_text(
            '\n'.join(labels[frame]) + '\n')
        (root / 'training' / 'calib' / f'{name}.txt').write_text(calib)
    (root / 'ImageSets' / 'train.txt').write_text(
        ''.join('%06d\n' % frame for frame in FRAME_IDS))
    create_kitti_mono_infos(str(root), str(root), workers=0,
                            splits=('train', ))
    return {frame: parse_labels(lines) for frame, lines in labels.items()}


@pytest.fixture(scope='module')
def kitti(official, tmp_path_factory):
    """The root, its label rows, and the official results of every case."""
    root = tmp_path_factory.mktemp('parity_data') / 'kitti'
    rows = write_root(root)
    cases_json = root.parent / 'cases.json'
    cases_json.write_text(
        json.dumps(dict(cases=[official_case(spec) for spec in CASES])))
    out = root.parent / 'official.npz'
    official.run('data_targets', root, cases_json, out)
    with np.load(out) as npz:
        results = {key: npz[key] for key in npz.files}
    return dict(root=str(root) + '/', rows=rows, official=results)


def run_plugin(root, spec):
    """The packed sample, its targets and its normalised input."""
    dataset, cfg = config_train_dataset(root, augment=not spec.get('off'))
    index = FRAME_IDS.index(spec['frame'])
    with ExitStack() as stack:
        sources = []
        if not spec.get('off'):
            scripted = load_scripted()
            for module, script in plugin_draws(spec):
                source = scripted.ScriptedRandom(module.__name__, script)
                sources.append(source)
                stack.enter_context(
                    mock.patch.object(module, 'np',
                                      scripted.NumpyWithRandom(source)))
        packed = dataset.prepare_data(index)
    for source in sources:
        assert not source.unused(), (source.site, source.unused())
    sample = packed['data_samples']
    head = MODELS.build(dict(cfg.model.bbox_head, train_cfg=None))
    target, = head.get_targets([sample])
    preprocessor = MODELS.build(cfg.model.data_preprocessor)
    inputs = preprocessor(
        dict(inputs=dict(img=[packed['inputs']['img']]),
             data_samples=[sample]),
        training=True)['inputs']['imgs'][0]
    classes = dataset.metainfo['classes']
    return sample, target, inputs.numpy(), classes


def kept_rows(sample, rows, frames):
    """(frame, label row) of each packed object, by its 3D box."""
    boxes = sample.gt_instances_3d.bboxes_3d.tensor.double().numpy()
    keys = boxes[:, [1, 2, 3, 4, 5]]  # y, z, l, h, w
    kept = []
    for key in keys:
        found = [(frame, int(i)) for frame in frames
                 for i in np.flatnonzero(
                     np.abs(rows[frame] - key).max(axis=1) < 1e-4)]
        assert len(found) == 1, (key, found)
        kept.append(found[0])
    return kept


def xyxy_to_cxcywh(boxes):
    x1, y1, x2, y2 = boxes.T
    return np.stack([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1], 1)


#: One uint8 level after normalisation, in the channel where it is smallest
#: (std 0.229).
LEVEL = 1 / 255 / 0.229
#: Field -> (absolute tolerance, why).
TOLERANCES = dict(
    # float32 targets of values < 1 (1 ulp: 6e-8), computed in float64 from
    # float32 (official) or float64 (plugin) intrinsics
    boxes_3d=(1e-6, '1.3e-3 px'),
    boxes=(1e-6, '1.3e-3 px'),
    size_2d=(1e-3, 'px'),
    # float32 z times the crop scale: 1 float32 ulp is 7.6e-6 at 70 m (the
    # mmdet3d depth is P2[2, 3] = 2.7e-3 off)
    depth=(2e-5, 'm'),
    size_3d=(0.0, 'the same label text'),
    src_size_3d=(0.0, 'the same label text'),
    heading_res=(1e-5, 'rad, float32'),
    calib=(1e-4, 'float32 P2 against the parsed text'),
    # float32 normalisation in two orders: (x / 255 - m) / s against
    # (x - 255 m) / (255 s); a 1-level difference of the uint8 image
    # is at least 0.017 (LEVEL)
    inputs=(1e-5, 'normalised units'),
)


def max_difference(official, plugin):
    """max |official - plugin| (absolute and relative to max |official|)."""
    official = np.asarray(official, np.float64)
    plugin = np.asarray(plugin, np.float64).reshape(official.shape)
    if not official.size:
        return dict(max_abs=0.0, max_rel=0.0)
    worst = float(np.abs(official - plugin).max())
    scale = float(np.abs(official).max())
    return dict(max_abs=worst, max_rel=worst / scale if scale else 0.0)


def official_fields(results, name):
    """The official arrays of case ``name``."""
    prefix = name + '/'
    return {key[len(prefix):]: value for key, value in results.items()
            if key.startswith(prefix)}


@pytest.mark.parametrize('spec', CASES, ids=[c['name'] for c in CASES])
def test_data_parity(kitti, spec):
    official = official_fields(kitti['official'], spec['name'])
    sample, target, inputs, classes = run_plugin(kitti['root'], spec)
    frames = [spec['frame']] + ([spec['partner']]
                                if spec.get('partner') else [])
    gt_3d, gt_2d = sample.gt_instances_3d, sample.gt_instances
    ori_cam2img = np.asarray(sample.metainfo['ori_cam2img'])[:3]
    # official field -> (official values, plugin values)
    pairs = dict(
        boxes_3d=(official['boxes_3d'], target['box6d']),
        boxes=(official['boxes'],
               xyxy_to_cxcywh(target['bboxes'].double().numpy())),
        size_2d=(official['size_2d'],
                 xyxy_to_cxcywh(gt_2d.bboxes.double().numpy())[:, 2:]),
        depth=(official['depth'][:, 0], target['depth']),
        size_3d=(official['size_3d'], target['size_3d']),
        src_size_3d=(official['src_size_3d'], target['size_3d']),
        heading_res=(official['heading_res'][:, 0], target['heading_res']),
        calib=(np.concatenate([official['calib'][None],
                               official['calibs']]),
               np.broadcast_to(ori_cam2img,
                               (1 + len(official['calibs']), 3, 4))),
        inputs=(official['inputs'], inputs))
    report = {name: max_difference(*pair) for name, pair in pairs.items()}
    # which label rows are kept, in order (the main frame's first)
    plugin_rows = kept_rows(sample, kitti['rows'], frames)
    official_rows = [tuple(r) for r in official['rows'].tolist()]
    report['kept'] = dict(official=official_rows, plugin=plugin_rows)
    region = sample.gt_region_mask.numpy()
    report['obj_region_pixels'] = int(official['obj_region'].sum())
    report['obj_region_pixels_differing'] = int(
        (region != official['obj_region']).sum())
    report['inputs_values_differing_by_a_level'] = int(
        (np.abs(official['inputs'] - inputs) > LEVEL / 2).sum())
    print(f"\n{spec['name']}: {json.dumps(report)}")

    assert plugin_rows == official_rows
    assert [OFFICIAL_CLASSES[i] for i in official['labels']] == [
        classes[i] for i in target['labels'].tolist()
    ]
    np.testing.assert_array_equal(official['heading_bin'][:, 0],
                                  target['heading_bin'].numpy())
    np.testing.assert_array_equal(official['img_size'],
                                  sample.metainfo['ori_shape'][::-1])
    np.testing.assert_array_equal(region, official['obj_region'])
    for name, (atol, why) in TOLERANCES.items():
        worst = report[name]['max_abs']
        assert worst <= atol, (
            f'{name}: max |diff| {worst:.3g} > {atol} ({why})')
    assert len(gt_3d.labels_3d) == len(official_rows)
