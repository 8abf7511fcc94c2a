# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPLoadImageFromFile (``datasets/transforms/loading.py``): BGR images
with their shapes, errors naming the file and the sample.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import numpy as np
import pytest

from projects.MonoDGP.monodgp.datasets import (ImageLoadError,
                                               MonoDGPLoadImageFromFile)
from transform_utils import empty_info, random_image, write_png


def test_missing_image_names_file_and_sample(tmp_path):
    info = empty_info(str(tmp_path / 'nope' / '000123.png'))
    info['sample_idx'] = 42
    with pytest.raises(ImageLoadError, match=r'000123\.png.*sample 42'):
        MonoDGPLoadImageFromFile()(info)


def test_corrupt_image_names_file_and_sample(tmp_path):
    path = tmp_path / '000007.png'
    path.write_bytes(b'this is not a png')
    info = empty_info(str(path))
    info['sample_idx'] = 3
    with pytest.raises(ImageLoadError, match=r'000007\.png.*sample 3'):
        MonoDGPLoadImageFromFile()(info)


def test_loaded_image_is_bgr_with_shapes(tmp_path):
    img = random_image(5, (20, 30))
    info = empty_info(write_png(tmp_path / 'a.png', img))
    out = MonoDGPLoadImageFromFile()(info)
    np.testing.assert_array_equal(out['img'], img)
    assert out['img_shape'] == (20, 30) and out['ori_shape'] == (20, 30)
