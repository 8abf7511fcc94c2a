# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Every flag of every tool has help text: each ``add_argument`` call in
``tools/`` and in the package code that builds the tools' parsers has a
``help=``."""
import ast
from pathlib import Path

from model_utils import REPO

REPO = Path(REPO)
PARSER_CODE = (*sorted((REPO / 'tools').rglob('*.py')),
               *sorted((REPO / 'projects' / 'MonoDGP').rglob('*.py')))


def arguments_without_help(path: Path, root: Path = REPO) -> list:
    missing = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call)
                and getattr(node.func, 'attr', None) == 'add_argument'
                and 'help' not in {k.arg for k in node.keywords}):
            names = [a.value for a in node.args
                     if isinstance(a, ast.Constant)]
            missing.append(f'{path.relative_to(root)}:{node.lineno} {names}')
    return missing


def test_every_argument_has_help():
    missing = [m for path in PARSER_CODE for m in arguments_without_help(path)]
    assert not missing, '\n'.join(missing)


def test_the_check_sees_a_flag_without_help(tmp_path):
    path = tmp_path / 'tool.py'
    path.write_text("p.add_argument('--a', help='x')\n"
                    "p.add_argument('--b', type=int)\n")
    assert arguments_without_help(path, tmp_path) == ["tool.py:2 ['--b']"]
