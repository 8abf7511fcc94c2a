# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The optional packages of deployment (``requirements/deploy.txt``).

The plugin runs without them; what needs one raises
:class:`BackendUnavailableError`, which the tools print as one line.
"""
import importlib.util

from ..errors import InputError

__all__ = ['BackendUnavailableError', 'package_available',
           'require_package', 'INSTALL_HINT']

INSTALL_HINT = 'pip install -r requirements/deploy.txt'


class BackendUnavailableError(InputError, ImportError):
    """An optional package of deployment is not installed."""


def package_available(name: str) -> bool:
    """Whether the package ``name`` can be imported."""
    return importlib.util.find_spec(name) is not None


def require_package(name: str, purpose: str) -> None:
    """Raise :class:`BackendUnavailableError` unless ``name`` imports.

    Args:
        name (str): Package, e.g. ``'onnx'``.
        purpose (str): What needs it, for the message.
    """
    if not package_available(name):
        raise BackendUnavailableError(
            f'{purpose} needs the {name} package: {INSTALL_HINT}')
