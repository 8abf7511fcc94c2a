# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Scripted stand-ins for ``numpy.random`` at one call site.

Used on both sides of a parity test (numpy only: no mmdet, no plugin, no
official import), to force each random draw of a data pipeline to a given
value: a module's global ``np`` (or ``random``) is replaced by an object
whose random functions return the next scripted raw draw, which the
module's own code then turns into a decision (``u < p``), a parameter or
an index, as it does with numpy's draws.

Raw draws, per function:

- ``random()``, ``rand()``: a float in [0, 1).
- ``randn()``: a float (a standard normal draw).
- ``randint(n)``: an int in [0, n).
- ``uniform(low, high)``: the value itself, checked to be in [low, high].
- ``choice(a)``: an int index into ``a`` (numpy draws an integer);
  ``choice(a, p=p)``: a float u in [0, 1), mapped to ``a`` by numpy's
  rule (the first item whose cumulative probability exceeds u).
"""
from typing import Dict, List, Sequence

import numpy as np

__all__ = ['ScriptedRandom', 'NumpyWithRandom']


class ScriptedRandom:
    """Returns scripted raw draws, one queue per function name.

    Args:
        site (str): Name of the call site, for messages.
        script (dict[str, list]): Function name -> draws, in call order.
    """

    def __init__(self, site: str, script: Dict[str, Sequence]) -> None:
        self.site = site
        self.queues = {name: list(draws) for name, draws in script.items()}

    def _next(self, name: str):
        queue = self.queues.get(name)
        if not queue:
            raise AssertionError(
                f'{self.site}: unscripted call of np.random.{name}')
        return queue.pop(0)

    def unused(self) -> Dict[str, List]:
        """Draws that were scripted but not used, per function."""
        return {name: q for name, q in self.queues.items() if q}

    def random(self, size=None) -> float:
        assert size is None, size
        value = float(self._next('random'))
        assert 0.0 <= value < 1.0, value
        return value

    def rand(self) -> float:
        value = float(self._next('rand'))
        assert 0.0 <= value < 1.0, value
        return value

    def randn(self) -> float:
        return float(self._next('randn'))

    def randint(self, low: int, high=None) -> int:
        low, high = (0, low) if high is None else (low, high)
        value = int(self._next('randint'))
        assert low <= value < high, (value, low, high)
        return value

    def uniform(self, low: float = 0.0, high: float = 1.0) -> float:
        value = float(self._next('uniform'))
        assert low <= value <= high, (value, low, high)
        return value

    def choice(self, a, p=None):
        items = list(a)
        if p is None:
            index = int(self._next('choice'))
        else:
            draw = float(self._next('choice'))
            assert 0.0 <= draw < 1.0, draw
            index = int(np.searchsorted(np.cumsum(p), draw, side='right'))
        return items[index]


class NumpyWithRandom:
    """``numpy`` with ``random`` replaced (for a module's global ``np``).

    Args:
        random (ScriptedRandom): What ``np.random`` becomes.
    """

    def __init__(self, random: ScriptedRandom) -> None:
        self.random = random

    def __getattr__(self, name: str):
        return getattr(np, name)
