# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Every tensor the model makes lands on the device of its inputs: a
training step (data preprocessor, loss, backward, optimizer step) and a
predict step of the default config run with parameters and data on a
fake CUDA device (``fake_cuda_utils``), so that a CPU tensor meeting a
CUDA one fails here rather than on the first GPU that runs it, and the
training step reads the device only where it must. The bf16 predict run
traces the bf16 code path's devices; its autocast itself needs CUDA and is
off here (``tools/misc/gpu_check.py`` checks it on a GPU)."""
import os.path as osp

import pytest
import torch
from mmdet3d.registry import MODELS
from mmengine.config import Config

from fake_cuda_utils import (CUDA, DeviceMismatchError, FakeCudaMode,
                             device_of, needs_indexing_modes, tag,
                             to_fake_cuda)
from model_utils import make_sample, set_scope

DEFAULT = 'projects/MonoDGP/configs/monodgp_kitti.py'
TINY = (64, 128)
pytestmark = needs_indexing_modes
#: the one place the model leaves the device: the Hungarian solver (scipy)
CPU_STEPS = ('group_hungarian_assigner.py', )


@pytest.fixture(scope='module')
def model():
    set_scope()
    cfg = Config.fromfile(DEFAULT).model
    cfg.backbone.init_cfg = None
    torch.manual_seed(0)
    model = MODELS.build(cfg)
    model.init_weights()
    model.data_preprocessor._device = CUDA  # what model.cuda() sets
    return to_fake_cuda(model)


def raw_batch(num_gts=(2, 0)):
    """What the dataloader hands the preprocessor: uint8 CPU images."""
    gen = torch.Generator().manual_seed(0)
    imgs = [torch.randint(0, 255, (3, *TINY), generator=gen,
                          dtype=torch.uint8) for _ in num_gts]
    samples = [make_sample(n, TINY, seed=i) for i, n in enumerate(num_gts)]
    return dict(inputs=dict(img=imgs), data_samples=samples)


def _outside_cpu_steps(islands):
    return [where for where in islands
            if not any(step in where for step in CPU_STEPS)]


def test_training_step_stays_on_the_device(model):
    from projects.MonoDGP.monodgp.engine import MonoDGPAdamW
    model.train()
    optimizer = MonoDGPAdamW(model.parameters(), lr=1e-4, weight_decay=1e-4)
    with FakeCudaMode() as mode:
        data = model.data_preprocessor(raw_batch(), True)
        assert device_of(data['inputs']['imgs']) == 'cuda'
        losses = model(**data, mode='loss')
        loss = sum(losses.values())
        assert all(device_of(v) == 'cuda' for v in losses.values())
        loss.backward()
        optimizer.step()
    assert _outside_cpu_steps(mode.cpu_islands) == []
    assert mode.checked > 1000 and mode.cuda_outputs > 1000
    moments = [t for state in optimizer.state.values()
               for t in state.values() if torch.is_tensor(t) and t.dim()]
    assert moments and all(device_of(t) == 'cuda' for t in moments)


#: CPU code that runs here only because the fake CUDA tensors are CPU ones:
#: on a GPU mmcv's deformable-attention kernel samples instead
CPU_ONLY_CODE = ('sparse_deformable_sampling.py', )
#: every wait of the host for the device in a training step: one copy of
#: all decoder layers' cost matrices to the Hungarian solver, one of the
#: logged loss values
HOST_SYNCS_PER_STEP = [
    'cpu at group_hungarian_assigner.py', 'tolist at monodgp.py'
]


def test_training_step_waits_for_the_device_twice(model):
    """mmengine's ``train_step`` (preprocessor, loss, ``parse_losses``,
    backward, optimizer step) of the default config: the host reads the
    device only where :data:`HOST_SYNCS_PER_STEP` says."""
    from mmengine.optim import OptimWrapper

    from projects.MonoDGP.monodgp.engine import MonoDGPAdamW
    model.train()
    wrapper = OptimWrapper(
        MonoDGPAdamW(model.parameters(), lr=1e-4, weight_decay=1e-4))
    with FakeCudaMode() as mode:
        log_vars = model.train_step(raw_batch(num_gts=(3, 2)), wrapper)
    assert len(log_vars) == 36
    syncs = [where for where in mode.host_syncs
             if not any(code in where for code in CPU_ONLY_CODE)]
    assert sorted(map(_op_and_file, syncs)) == sorted(
        HOST_SYNCS_PER_STEP), syncs


def _op_and_file(where):
    """``'tolist at /x/monodgp.py:12 (f)'`` -> ``'tolist at monodgp.py'``."""
    op, _, place = where.partition(' at ')
    return f"{op} at {osp.basename(place.split(':')[0])}"


@pytest.mark.parametrize('precision', ['fp32', 'bf16'])
def test_predict_step_stays_on_the_device(model, precision):
    model.inference_precision = precision
    model.bbox_head.test_cfg = dict(model.bbox_head.test_cfg, score_thr=0.0)
    model.eval()
    with FakeCudaMode() as mode, torch.no_grad():
        data = model.data_preprocessor(raw_batch(), False)
        results = model(**data, mode='predict')
    assert mode.cpu_islands == []
    for result in results:
        pred = result.pred_instances_3d
        assert len(pred) > 0
        assert device_of(pred.bboxes_3d.tensor) == 'cuda'
        assert device_of(pred.scores_3d) == 'cuda'


class _Offsets(torch.nn.Module):

    def __init__(self, device_of_input: bool):
        super().__init__()
        self.scale = torch.nn.Parameter(torch.ones(4))
        self.device_of_input = device_of_input

    def forward(self, x):
        kwargs = dict(device=x.device) if self.device_of_input else {}
        return x * self.scale + torch.arange(4.0, **kwargs)


def test_the_check_catches_a_tensor_made_on_the_cpu():
    module = to_fake_cuda(_Offsets(device_of_input=False))
    x = tag(torch.ones(2, 4), 'cuda')
    with FakeCudaMode(), pytest.raises(DeviceMismatchError, match='add'):
        module(x)
    with FakeCudaMode(), pytest.raises(DeviceMismatchError, match='numpy'):
        x.numpy()
    module.device_of_input = True
    with FakeCudaMode():
        assert x.is_cuda and x.device == CUDA
        out = module(x)
        assert device_of(out) == 'cuda' and device_of(out.cpu()) == 'cpu'
        assert device_of(torch.zeros(1).cuda()) == 'cuda'
        assert device_of(torch.zeros(1).to(x.device)) == 'cuda'
