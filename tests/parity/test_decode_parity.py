# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Decode parity: the official tester's result file and ``tools/test.py``'s
on KITTI frame 000007 with the same (perturbed official) weights.

The official side (``official/decode_frame.py``) runs the official
``build_dataloader`` and ``Tester.inference``: the model, then
``extract_dets_from_outputs`` + ``decode_detections`` (threshold 0.2,
top-50) and ``save_results``. The plugin side converts the same weights
(``official_checkpoint.convert_state_dict``) and runs ``tools/test.py
monodgp_kitti.py --format-only``, whose metric writes the official result
files (``MonoDGPKittiMetric(protocol='official')``). Every line must be the
same detection, in the same order, with the same class and every value
equal to the printed 2 decimals (a value may differ by one unit of the
last decimal where the two float computations straddle a rounding
boundary).
"""
import os.path as osp
import shutil

import pytest
import torch
from PIL import Image

from model_utils import REPO, run_tool_script
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.monodgp.official_checkpoint import (convert_state_dict,
                                                          extract_state_dict)

FRAME = '000007'
FRAME_ROOT = osp.join(REPO, 'tests', 'data', 'kitti_000007')
CONFIG = osp.join(REPO, 'projects', 'MonoDGP', 'configs', 'monodgp_kitti.py')
PERTURB_SEED = 1
#: One unit of the printed last decimal, plus float slack.
LAST_DIGIT = 0.01 + 1e-9
#: Values of a result line after the class name.
NUM_VALUES = 15
#: The official 0.2 threshold keeps 25 of the 50 top-k detections here
#: (``official/decode_frame.py`` shifts the class biases so).
NUM_KEPT = 25


def kitti_folder(root):
    """Frame 000007 as a val split; its palette PNG saved as RGB (the
    official loader, PIL, keeps a palette image single-channel)."""
    (root / 'ImageSets').mkdir(parents=True)
    for split in ('train', 'val'):  # the official loaders build both
        (root / 'ImageSets' / f'{split}.txt').write_text(FRAME + '\n')
    for sub in ('calib', 'label_2'):
        shutil.copytree(osp.join(FRAME_ROOT, 'training', sub),
                        root / 'training' / sub)
    (root / 'training' / 'image_2').mkdir()
    Image.open(osp.join(FRAME_ROOT, 'training', 'image_2',
                        f'{FRAME}.png')).convert('RGB').save(
                            root / 'training' / 'image_2' / f'{FRAME}.png')
    create_kitti_mono_infos(str(root), str(root))
    return root


def read_lines(path):
    """``(class, [15 values])`` per line."""
    rows = []
    for line in open(path).read().splitlines():
        fields = line.split()
        assert len(fields) == 1 + NUM_VALUES, line
        rows.append((fields[0], [float(v) for v in fields[1:]]))
    return rows


@pytest.fixture(scope='module')
def decoded(official, tmp_path_factory):
    """Both result files of the frame, and the official model file."""
    tmp = tmp_path_factory.mktemp('decode_parity')
    root = kitti_folder(tmp / 'kitti')
    out = tmp / 'official'
    out.mkdir()
    official.run('decode_frame', root, out, PERTURB_SEED)
    golden = torch.load(out / 'official_model.pth', map_location='cpu',
                        weights_only=True)

    from mmdet3d.registry import MODELS
    from mmengine.config import Config

    from model_utils import set_scope
    set_scope()
    model_cfg = Config.fromfile(CONFIG).model
    model_cfg.backbone.init_cfg = None
    model = MODELS.build(model_cfg)
    ckpt = tmp / 'converted.pth'
    torch.save(
        {
            'state_dict':
            convert_state_dict(extract_state_dict(golden),
                               model.state_dict())
        }, ckpt)
    submission = tmp / 'submission'
    proc = run_tool_script(
        'test.py', CONFIG, ckpt, '--work-dir', tmp / 'work', '--format-only',
        '--submission-dir', submission, '--cfg-options',
        'model.backbone.init_cfg=None',
        f'test_dataloader.dataset.data_root={root}/',
        'test_dataloader.dataset.ann_file=kitti_infos_val.pkl',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        f'test_evaluator.ann_file={root}/kitti_infos_val.pkl')
    assert proc.returncode == 0, proc.stderr[-3000:]
    return dict(
        official=read_lines(out / 'outputs' / 'monodgp' / 'outputs' /
                            'data' / f'{FRAME}.txt'),
        plugin=read_lines(submission / 'pred_instances_3d' /
                          f'{FRAME}.txt'),
        golden=golden,
        root=root,
        model=model)


@pytest.mark.slow
def test_same_detections_in_the_same_order(decoded):
    official, plugin = decoded['official'], decoded['plugin']
    assert len(official) == NUM_KEPT
    assert {name for name, _ in official} == {'Car', 'Pedestrian', 'Cyclist'}
    assert [name for name, _ in plugin] == [name for name, _ in official]
    worst, off_by_one = 0.0, 0
    for (_, ours), (_, theirs) in zip(plugin, official):
        for a, b in zip(ours, theirs):
            worst = max(worst, abs(a - b))
            off_by_one += a != b
    print(f'\ndecode parity, frame {FRAME}: {len(official)} lines x '
          f'{NUM_VALUES} values, {off_by_one} differ by one unit of the '
          f'2nd decimal, largest difference {worst:.3f}')
    assert worst <= LAST_DIGIT
    # the official writer's fixed fields: truncation 0.0, occlusion 0
    assert all(values[:2] == [0.0, 0.0] for _, values in plugin)


@pytest.mark.slow
def test_the_network_input_is_the_official_one(decoded):
    """Diagnostic of the line comparison: the plugin's test pipeline and
    data preprocessor give the official network input."""
    from mmdet3d.registry import DATASETS
    from mmengine.config import Config

    cfg = Config.fromfile(CONFIG)
    dataset_cfg = cfg.test_dataloader.dataset
    dataset_cfg.update(
        data_root=f"{decoded['root']}/", ann_file='kitti_infos_val.pkl')
    data = DATASETS.build(dataset_cfg)[0]
    batch = decoded['model'].data_preprocessor(
        dict(inputs=dict(img=[data['inputs']['img']]),
             data_samples=[data['data_samples']]), False)
    ours = batch['inputs']['imgs']
    theirs = decoded['golden']['inputs']['img']
    assert ours.shape == theirs.shape
    diff = float((ours - theirs).abs().max())
    print(f'\nnetwork input, frame {FRAME}: max abs difference {diff:.2e}')
    # a few grey levels at most (PIL's bilinear affine on both sides;
    # one grey level is 1 / 255 / 0.225 = 0.017 after normalisation)
    assert diff < 0.1
