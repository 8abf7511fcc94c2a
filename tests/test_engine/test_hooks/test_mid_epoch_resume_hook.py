# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPMidEpochResumeHook (``engine/hooks/mid_epoch_resume_hook.py``): a
run killed mid-epoch or at an epoch end resumes exactly.

The runs train the toy mmengine model of ``training_utils`` (dropout +
random noise in the dataset, so resume equality also covers the RNG) through
the plugin's ``MonoDGPRunner``. The slow tier resumes the real MonoDGP
(ResNet-18, 128x256 synthetic images).
"""
import copy

import numpy as np
import pytest
import torch
from torch.utils.data import Dataset

from training_utils import TOTAL, Recorder, Stop, make_runner


@pytest.mark.parametrize('stop_after', [3, 6, 8])
def test_resume_mid_epoch_continues_exactly(tmp_path, reference, stop_after):
    first = Recorder(stop_after=stop_after)
    with pytest.raises(Stop):
        make_runner(tmp_path, first).train()
    assert first.losses == reference.losses[:stop_after]
    second = Recorder()
    runner = make_runner(tmp_path, second, resume=True)
    runner.train()
    assert runner.iter == TOTAL
    assert second.batches == reference.batches[stop_after:]
    np.testing.assert_allclose(second.losses, reference.losses[stop_after:],
                               rtol=0, atol=1e-6)
    assert runner.optim_wrapper.get_lr()['lr'] == pytest.approx([5e-4])


def test_resume_from_epoch_end_continues_exactly(tmp_path, reference):
    first = Recorder(stop_after=8)
    with pytest.raises(Stop):
        make_runner(tmp_path, first, ckpt_by_epoch=True).train()
    second = Recorder()
    make_runner(tmp_path, second, ckpt_by_epoch=True, resume=True).train()
    assert second.batches == reference.batches[6:]
    np.testing.assert_allclose(second.losses, reference.losses[6:],
                               rtol=0, atol=1e-6)


class SyntheticMonoDataset(Dataset):
    """The synthetic samples of ``model_utils`` as packed dataset items."""

    def __init__(self, num=3, shape=(64, 128)):
        from model_utils import make_sample
        self.samples = [make_sample(1 + i % 3, shape, seed=i)
                        for i in range(num)]
        gen = torch.Generator().manual_seed(0)
        self.imgs = torch.randint(0, 256, (num, 3, *shape), generator=gen,
                                  dtype=torch.uint8)

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, idx):
        return dict(inputs=dict(img=self.imgs[idx].clone()),
                    data_samples=copy.deepcopy(self.samples[idx]))


def _monodgp():
    from mmdet3d.registry import MODELS
    from model_utils import model_cfg, set_scope
    set_scope()
    torch.manual_seed(0)  # the same initial weights in every run
    cfg = model_cfg()
    cfg.backbone.depth = 18
    model = MODELS.build(cfg)
    model.init_weights()
    return model


@pytest.mark.slow
def test_monodgp_resume_mid_epoch_continues_exactly(tmp_path):
    """Real MonoDGP (dropout 0.1), one epoch of 3: killed after 1."""
    kwargs = dict(dataset=SyntheticMonoDataset(), collate='pseudo_collate',
                  optimizer=dict(type='AdamW', lr=2e-4, weight_decay=1e-4),
                  batch_size=1, max_epochs=1)
    reference = Recorder()
    make_runner(tmp_path / 'ref', reference, model=_monodgp(),
                **kwargs).train()
    first = Recorder(stop_after=1)
    with pytest.raises(Stop):
        make_runner(tmp_path / 'run', first, model=_monodgp(),
                    **kwargs).train()
    second = Recorder()
    make_runner(tmp_path / 'run', second, model=_monodgp(), resume=True,
                **kwargs).train()
    assert len(reference.losses) == 3
    assert first.losses == reference.losses[:1]
    assert second.batches == reference.batches[1:]
    np.testing.assert_allclose(second.losses, reference.losses[1:],
                               rtol=0, atol=1e-6)
