# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The one config loader of the plugin's APIs, tools and benchmarks."""
import copy
import os
from typing import Sequence, Union

from mmengine.config import Config, DictAction
from mmengine.registry import DefaultScope, init_default_scope
from mmengine.utils import import_modules_from_strings

__all__ = ['load_config', 'use_default_scope']


def _options_dict(options: Union[dict, Sequence[str], None]) -> dict:
    """``{key: value}`` of ``KEY=VALUE`` strings (as ``--cfg-options``
    parses them) or of a dict."""
    if not options:
        return {}
    if isinstance(options, dict):
        return dict(options)
    parsed = {}
    for option in options:
        key, sep, value = option.partition('=')
        if not sep:
            raise ValueError(f'a config option must be KEY=VALUE, got '
                             f'{option!r}')
        parsed[key] = DictAction._parse_iterable(value)
    return parsed


def use_default_scope(cfg: Config) -> None:
    """Make the config's ``default_scope`` (mmdet3d) the current one."""
    scope = cfg.get('default_scope', 'mmdet3d')
    current = DefaultScope.get_current_instance()
    if current is None or current.scope_name != scope:
        init_default_scope(scope)


def load_config(config: Union[str, os.PathLike, Config],
                cfg_options: Union[dict, Sequence[str], None] = None
                ) -> Config:
    """A config file (or a copy of a config) with ``cfg_options`` merged,
    its ``custom_imports`` (the plugin) imported and its ``default_scope``
    current.

    Args:
        config (str | Config): Config file or object.
        cfg_options (dict | Sequence[str], optional): Merged first; a dict
            (``{'model.backbone.depth': 18}``) or ``KEY=VALUE`` strings.

    Returns:
        Config: The config.
    """
    if isinstance(config, (str, os.PathLike)):
        cfg = Config.fromfile(str(config))
    else:
        cfg = copy.deepcopy(config)
    options = _options_dict(cfg_options)
    if options:
        cfg.merge_from_dict(options)
    if cfg.get('custom_imports'):
        import_modules_from_strings(**cfg.custom_imports)
    use_default_scope(cfg)
    return cfg
