# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""mmengine's ``DefaultSampler`` that can start its next pass mid-way.

:class:`MonoDGPResumableSampler` skips the first samples of its next pass and
calls a function when that pass starts, i.e. just before the first resumed
sample is loaded; ``MonoDGPMidEpochResumeHook`` uses both to continue a run
resumed from a checkpoint written in the middle of an epoch (the skip and
the restored random state).
"""
from typing import Callable, Iterator, Optional

from mmdet3d.registry import DATA_SAMPLERS
from mmengine.dataset import DefaultSampler

__all__ = ['MonoDGPResumableSampler']


@DATA_SAMPLERS.register_module()
class MonoDGPResumableSampler(DefaultSampler):
    """``DefaultSampler`` whose next pass can skip its first samples.

    Same arguments and order as :class:`mmengine.dataset.DefaultSampler`.
    ``len()`` stays the full epoch, so ``runner.max_iters`` is unchanged.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._skip = 0
        self._on_start: Optional[Callable[[], None]] = None

    def resume_from(self, num_samples: int,
                    on_start: Optional[Callable[[], None]] = None) -> None:
        """Skip ``num_samples`` (this rank's) in the next pass only.

        Args:
            num_samples (int): Samples of this rank already consumed.
            on_start (callable, optional): Called without arguments when
                the next pass starts, just before the first resumed sample
                is loaded (e.g. to restore the random state there).
        """
        self._skip = int(num_samples)
        self._on_start = on_start

    def __iter__(self) -> Iterator[int]:
        indices = list(super().__iter__())
        skip, self._skip = self._skip, 0
        if self._on_start is not None:
            on_start, self._on_start = self._on_start, None
            on_start()
        return iter(indices[skip:])
