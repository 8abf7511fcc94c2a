# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Config loading and runner building of ``tools/train.py`` and
``tools/test.py`` (mmdet3d's tools repeat this code in each script).

Both tools build ``MonoDGPRunner`` (weights-only checkpoints) for every
config that does not name its own ``runner_type``, the peer models' too."""
import datetime
import os.path as osp
from contextlib import contextmanager

import torch
import torch.distributed as torch_dist
from mmengine.config import Config
from mmengine.registry import RUNNERS

from ..errors import InputError
from .config import load_config
from .inference import init_runtime_model

__all__ = ['load_cfg', 'build_runner', 'setup_cpu_distributed',
           'close_distributed', 'distributed_run', 'run_exported_graph']


def load_cfg(args) -> Config:
    """``args.config`` with ``--launcher``, ``--cfg-options``,
    ``--trust-checkpoint`` and ``--work-dir`` applied (default work dir:
    ``./work_dirs/<config>``)."""
    cfg = load_config(args.config, args.cfg_options)
    cfg.launcher = args.launcher
    if getattr(args, 'trust_checkpoint', False):
        cfg.trust_checkpoint = True
    if args.work_dir is not None:
        cfg.work_dir = args.work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs',
                                osp.splitext(osp.basename(args.config))[0])
    return cfg


def setup_cpu_distributed(cfg: Config) -> None:
    """Lets ``--launcher pytorch`` run on machines without CUDA (gloo).

    mmengine 0.10 calls ``torch.cuda.set_device`` in ``init_dist`` (absent
    from a CPU-only torch) and gives DDP ``device_ids=[LOCAL_RANK]``, which
    DDP refuses for a CPU module. So, without CUDA, the process group is
    created here with the config's backend (``gloo`` unless a CPU-capable
    one is set) before the runner would, and the DDP wrapper gets
    ``device_ids=None``. A no-op with CUDA or without a launcher.

    Args:
        cfg (Config): The run's config, changed in place.
    """
    if cfg.get('launcher', 'none') == 'none' or torch.cuda.is_available():
        return
    env_cfg = dict(cfg.get('env_cfg') or {})
    dist_cfg = dict(env_cfg.get('dist_cfg') or {})
    if dist_cfg.get('backend', 'nccl') == 'nccl':
        dist_cfg['backend'] = 'gloo'
    cfg.env_cfg = dict(env_cfg, dist_cfg=dist_cfg)
    wrapper_cfg = cfg.get('model_wrapper_cfg') or dict(
        type='MMDistributedDataParallel', broadcast_buffers=False,
        find_unused_parameters=cfg.get('find_unused_parameters', False))
    wrapper_cfg.setdefault('device_ids', None)
    cfg.model_wrapper_cfg = wrapper_cfg
    if cfg.launcher == 'pytorch' and not torch_dist.is_initialized():
        init_args = dict(dist_cfg)
        if init_args.get('timeout') is not None:  # seconds, as mmengine
            init_args['timeout'] = datetime.timedelta(
                seconds=init_args['timeout'])
        torch_dist.init_process_group(**init_args)


def close_distributed(barrier: bool = True) -> None:
    """Destroy the default process group, if the run made one (mmengine
    leaves it alive; torch 2.16 aborts a process that exits so: "terminate
    called without an active exception"), after a barrier unless
    ``barrier`` is False: a rank that destroys its group while another
    still uses it can abort the same way."""
    if torch_dist.is_available() and torch_dist.is_initialized():
        if barrier:
            torch_dist.barrier()
        torch_dist.destroy_process_group()


@contextmanager
def distributed_run():
    """Close the process group after the block: with a barrier when the
    block ends normally, without one after an exception (the other ranks
    may never reach it)."""
    try:
        yield
    except BaseException:
        close_distributed(barrier=False)
        raise
    close_distributed()


def build_runner(cfg: Config):
    """``MonoDGPRunner``, or the config's ``runner_type``."""
    from .. import MonoDGPRunner
    setup_cpu_distributed(cfg)
    if 'runner_type' not in cfg:
        return MonoDGPRunner.from_cfg(cfg)
    return RUNNERS.build(cfg)


def run_exported_graph(runner, model_file: str, backend: str,
                       threads=None) -> None:
    """Make ``runner`` test an exported graph instead of its torch model.

    ``runner.test()`` then evaluates what a deployment runs (the config's
    pipeline, dataloader and metric, unchanged) with the graph of
    ``tools/deployment/export_onnx.py`` in ONNX Runtime or OpenVINO, the
    model of ``tools/infer.py --backend``. mmengine's test loop calls only
    ``eval()`` and ``test_step`` of the model, which the graph's
    ``RuntimeDetector`` has.

    Args:
        runner (MonoDGPRunner): Built from a config without ``load_from``.
        model_file (str): The exported ``.onnx``.
        backend (str): One of ``deployment.BACKENDS``.
        threads (int, optional): Runtime threads (default: its own).

    Raises:
        InputError: With a distributed launcher (one process runs a graph).
        BackendUnavailableError: If the backend's package is missing.
        FileNotFoundError: If ``model_file`` is missing.
    """
    if runner.distributed:
        raise InputError(f'--backend {backend} tests in one process: run '
                         'it with --launcher none')
    runner.model = init_runtime_model(runner.cfg, model_file, backend,
                                      threads=threads)
    runner.checkpoint_provenance = f'the exported graph {model_file} in ' \
        f'{backend}'
