# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools are command lines only: no file under ``tools/`` is imported
by a test, by the plugin package or by another tool (their reusable code
lives in the package, or for measurements in ``projects/MonoDGP/
benchmarks/``; a test runs a tool as a subprocess), and ``tools/`` is
grouped as ``docs/tools.md`` says.

A file counts as imported when some Python file of ``tests/``,
``projects/`` or ``tools/``

- imports ``tools`` or ``tools.<...>`` as a module;
- imports a tool by its bare module name (``import benchmark`` with the
  tool's folder on ``sys.path``);
- puts a ``tools`` folder of this repository on ``sys.path``, or loads a
  file of it with ``importlib.util.spec_from_file_location``.

The last two are found in the call's arguments, with the names they use
resolved to their module-level assignments; ``tools`` folders of other
projects (mmdet3d's, the official code's harness in ``shared/``) are not
this repository's.
"""
import ast
import re
from pathlib import Path

import pytest

import model_utils

REPO = Path(model_utils.REPO)
SCANNED = ('tests', 'projects', 'tools')
#: a string naming a ``tools`` folder: ``'tools'``, ``"tools/..."``, ...
TOOLS_LITERAL = re.compile(r"""['"/]tools(['"/]|$)""")
#: the ``tools`` folders of other projects
FOREIGN_TOOLS = ('mmdet3d', 'shared')
#: what docs/tools.md names under tools/
TOOL_GROUPS = {'analysis_tools', 'dataset_converters', 'model_converters',
               'deployment', 'misc'}
TOP_LEVEL_TOOLS = {'train.py', 'test.py', 'dist_train.sh', 'dist_test.sh',
                   'create_data.py', 'infer.py', 'demo.py', 'install.sh',
                   'run.sh', 'prerequisites.sh', 'check_environment.py',
                   'build_wheelhouse.sh'}


def python_files():
    for folder in SCANNED:
        yield from sorted((REPO / folder).rglob('*.py'))


def tool_module_names():
    """Bare module names of the tools (``gpu_check``, ``benchmark``)."""
    return {path.stem for path in (REPO / 'tools').rglob('*.py')}


def assignments(tree, source):
    """Module-level ``NAME = expr``: name -> the source of ``expr``."""
    found = {}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    found[target.id] = ast.get_source_segment(
                        source, node.value)
    return found


def resolved(text, names, depth=3):
    """``text`` followed by the sources of the module-level names it uses
    (recursively, ``depth`` levels)."""
    parts = [text]
    for _ in range(depth):
        used = set(re.findall(r'[A-Za-z_]\w*', parts[-1])) & set(names)
        if not used:
            break
        parts.append(' '.join(names[name] for name in sorted(used)))
    return ' '.join(parts)


def names_this_repos_tools(text):
    return bool(TOOLS_LITERAL.search(text)) and not any(
        other in text for other in FOREIGN_TOOLS)


def imports_by_path(node):
    """Whether ``node`` calls ``sys.path.insert`` / ``sys.path.append`` or
    ``spec_from_file_location``."""
    func = node.func
    parts = []
    while isinstance(func, ast.Attribute):
        parts.insert(0, func.attr)
        func = func.value
    if isinstance(func, ast.Name):
        parts.insert(0, func.id)
    return parts[-1:] == ['spec_from_file_location'] or parts in (
        ['sys', 'path', 'insert'], ['sys', 'path', 'append'])


def tool_imports(path):
    """``(line, what)`` of every import of a tool in ``path``."""
    source = path.read_text()
    tree = ast.parse(source)
    names = assignments(tree, source)
    tools = tool_module_names()
    found = []
    for node in ast.walk(tree):
        modules = []
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            modules = [node.module]
        for module in modules:
            top = module.split('.')[0]
            if top == 'tools' or top in tools:
                found.append((node.lineno, f'import {module}'))
        if isinstance(node, ast.Call) and imports_by_path(node):
            text = resolved(ast.get_source_segment(source, node), names)
            if names_this_repos_tools(text):
                found.append((node.lineno, ast.get_source_segment(
                    source, node)))
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Subscript)
                and ast.get_source_segment(source, t.value) == 'sys.path'
                for t in node.targets):
            text = resolved(ast.get_source_segment(source, node), names)
            if names_this_repos_tools(text):
                found.append((node.lineno, ast.get_source_segment(
                    source, node)))
    return found


def test_no_file_under_tools_is_imported():
    found = [
        f'{path.relative_to(REPO)}:{line}: {what}'
        for path in python_files() for line, what in tool_imports(path)
    ]
    assert not found, 'tools imported as modules:\n' + '\n'.join(found)


@pytest.mark.parametrize('source, bad', [
    ("sys.path.insert(0, osp.join(osp.dirname(__file__), 'tools'))\n", 1),
    ("TOOL = osp.join(REPO, 'tools', 'x.py')\n"
     'spec = importlib.util.spec_from_file_location("x", TOOL)\n', 1),
    ('import gpu_check\nfrom tools.train import main\n', 2),
    ("sys.path[:0] = [osp.join(REPO, 'tools')]\n", 1),
    # other projects' tools and running a tool are fine
    ("BROWSE = osp.join(mmdet3d_root, '.mim', 'tools', 'x.py')\n"
     'sys.path.insert(0, osp.dirname(BROWSE))\n', 0),
    ("subprocess.run([sys.executable, osp.join(REPO, 'tools', 'x.py')])\n",
     0),
])
def test_the_check_finds_each_kind_of_import(tmp_path, source, bad):
    path = tmp_path / 'example.py'
    path.write_text(source)
    assert len(tool_imports(path)) == bad


def test_tools_are_grouped_as_the_docs_say():
    tools = REPO / 'tools'
    folders = {p.name for p in tools.iterdir() if p.is_dir()
               and p.name != '__pycache__'}
    files = {p.name for p in tools.iterdir() if p.is_file()}
    assert folders == TOOL_GROUPS
    assert files == TOP_LEVEL_TOOLS
    layout = (REPO / 'docs' / 'tools.md').read_text()
    for name in TOP_LEVEL_TOOLS:
        assert f'`tools/{name}`' in layout, name
    for group in TOOL_GROUPS:  # each grouped tool named with its folder
        assert f'`tools/{group}/`' in layout, group
        for path in (tools / group).glob('*.py'):
            assert f'`{path.name}`' in layout, path


def test_the_package_is_the_plugin():
    """No measurement, fixture or demo-data module inside the package: they
    live in ``benchmarks/``, ``tests/`` and ``demo/`` beside it."""
    package = REPO / 'projects' / 'MonoDGP' / 'monodgp'
    names = {p.relative_to(package).as_posix()
             for p in package.rglob('*.py')}
    assert not {n for n in names
                if n.startswith(('analysis/', 'demo_data/'))
                or 'benchmark' in n or 'synthetic' in n
                or 'official_cases' in n}, names
    # and nothing in the package imports them
    for path in package.rglob('*.py'):
        text = path.read_text()
        for outside in ('projects.MonoDGP.benchmarks', 'projects.MonoDGP.demo',
                        'waymo_official_cases'):
            assert outside not in text, f'{path} imports {outside}'
