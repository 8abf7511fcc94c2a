# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``projects/MonoDGP/metafile.yml`` (OpenMMLab's model-index format) parses
and names exactly the configs a user picks from: the top-level ones and the
backbones."""
from pathlib import Path

import yaml

from model_utils import REPO

PROJECT = Path(REPO) / 'projects' / 'MonoDGP'


def test_metafile_names_only_and_all_user_configs():
    meta = yaml.safe_load((PROJECT / 'metafile.yml').read_text())
    collections = {c['Name'] for c in meta['Collections']}
    configs = []
    for model in meta['Models']:
        assert model['In Collection'] in collections, model['Name']
        path = Path(REPO) / model['Config']
        assert path.is_file(), model['Config']
        assert model['Name'] == path.stem
        assert 'Results' not in model  # nothing trained with the plugin yet
        configs.append(path.relative_to(PROJECT / 'configs').as_posix())
    expected = sorted(
        p.relative_to(PROJECT / 'configs').as_posix()
        for pattern in ('*.py', 'backbones/*.py')
        for p in (PROJECT / 'configs').glob(pattern))
    assert sorted(configs) == expected
    for collection in meta['Collections']:
        assert (Path(REPO) / collection['README']).is_file()
