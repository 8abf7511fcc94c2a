# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The documentation names only what exists: every command shown in
``README.md``, ``docs/`` and ``projects/MonoDGP/README.md`` runs a tool that
exists and passes it only flags the tool accepts (a Python tool's
``--help``, a shell script's own text), and every tool, config and page
named exists."""
import functools
import re
import shlex
from pathlib import Path

import pytest

from model_utils import REPO, run_tool_script

REPO = Path(REPO)
DOCS = ('README.md', 'projects/MonoDGP/README.md',
        *sorted(p.relative_to(REPO).as_posix()
                for p in (REPO / 'docs').glob('*.md')))
#: Shell scripts that hand their flags to a Python tool.
FORWARDS = {'tools/dist_train.sh': 'tools/train.py',
            'tools/dist_test.sh': 'tools/test.py'}
#: Code-block languages whose lines are shell commands.
SHELL_BLOCKS = ('', 'bash', 'sh', 'shell', 'console')
TOOL = re.compile(r'(?<![\w./-])(tools/[\w./-]+\.(?:py|sh))')
CONFIG = re.compile(r'(?<![\w./-])((?:projects/MonoDGP/)?configs/'
                    r'[\w./-]+\.py)')
LINK = re.compile(r'\]\(([^)#\s]+)(?:#[^)]*)?\)')


def shown_commands(text: str) -> list:
    """The command lines of the shell code blocks (continuation lines
    joined, comments dropped) and the inline code spans that run a
    tool."""
    found = []
    for lang, body in re.findall(r'^```(\w*)\n(.*?)^```', text,
                                 re.M | re.S):
        if lang not in SHELL_BLOCKS:
            continue
        for line in re.sub(r'\\\n\s*', ' ', body).splitlines():
            line = re.sub(r'\s#\s.*$', '', line).strip()
            if TOOL.search(line):
                found.append(line)
    inline = re.sub(r'^```.*?^```', '', text, flags=re.M | re.S)
    for span in re.findall(r'`([^`\n]+)`', inline.replace('\n', ' ')):
        words = span.split()
        if words and words[0] in ('python', 'bash') and TOOL.search(span):
            found.append(span)
    return found


def _words(command: str) -> list:
    try:
        return shlex.split(command)
    except ValueError:  # an unbalanced quote in an example
        return command.split()


def tool_and_flags(command: str):
    """(tool path, the long flags given to it) of one command."""
    words = _words(command)
    for i, word in enumerate(words):
        if TOOL.fullmatch(word):
            tool, rest = word, words[i + 1:]
            break
    else:
        return None, []
    if '--' in rest:  # what follows goes to another program
        rest = rest[:rest.index('--')]
    flags = []
    for word in rest:
        word = word.strip('[]()')
        if word.startswith('--') and len(word) > 2:
            flags.append(re.split(r'[=\[\]|]', word)[0])
    return tool, flags


@functools.lru_cache(maxsize=None)
def accepted_text(tool: str) -> str:
    """What a tool says it accepts: its ``--help`` or its script text."""
    tool = FORWARDS.get(tool, tool)
    if tool.endswith('.sh'):
        return (REPO / tool).read_text()
    proc = run_tool_script(tool[len('tools/'):], '--help')
    assert proc.returncode == 0, f'{tool} --help: {proc.stderr[-2000:]}'
    return proc.stdout


def _accepts(tool: str, flag: str) -> bool:
    pattern = rf'(?<![\w-]){re.escape(flag)}(?![\w-])'
    return re.search(pattern, accepted_text(tool)) is not None


def problems(text: str, where: str = '', base: Path = REPO) -> list:
    """Everything ``text`` (a doc in folder ``base``) names that does not
    exist."""
    found = []
    for tool in sorted(set(TOOL.findall(text))):
        if not (REPO / tool).is_file():
            found.append(f'{where}: no tool {tool}')
    for config in sorted(set(CONFIG.findall(text))):
        if not (REPO / config).is_file():
            found.append(f'{where}: no config {config}')
    for target in sorted(set(LINK.findall(text))):
        if '://' in target or target.startswith('mailto:'):
            continue
        if not (base / target).exists():
            found.append(f'{where}: broken link {target}')
    for command in shown_commands(text):
        tool, flags = tool_and_flags(command)
        if tool is None or not (REPO / tool).is_file():
            continue
        for flag in flags:
            if not _accepts(tool, flag):
                found.append(f'{where}: {tool} takes no {flag} '
                             f'(`{command}`)')
    return found


@pytest.mark.parametrize('doc', DOCS)
def test_every_command_tool_flag_config_and_link_exists(doc):
    path = REPO / doc
    found = problems(path.read_text(), doc, path.parent)
    assert not found, '\n'.join(found)


def test_the_docs_show_commands():
    # the extraction finds what the README shows
    commands = shown_commands((REPO / 'README.md').read_text())
    tools = {tool_and_flags(c)[0] for c in commands}
    assert {'tools/train.py', 'tools/test.py', 'tools/demo.py'} <= tools


def test_a_renamed_flag_or_missing_file_is_found():
    doc = '\n'.join([
        '```bash',
        'python tools/test.py CONFIG CKPT --show-dir DIR \\',
        '    --no-such-flag  # a comment --nor-this',
        'bash tools/dist_train.sh CONFIG 2 --resume --sync-bnn torch',
        'bash tools/run.sh test -- -m slow --anything-after',
        '```',
        'Inline: `python tools/infer.py IMAGE [--score-thr T] [--scre-thr]`,',
        'a config projects/MonoDGP/configs/monodgp_nowhere.py, a tool ',
        '`tools/misc/nowhere.py` and a [page](docs/nowhere.md).',
    ])
    found = problems(doc)
    assert len(found) == 6, found
    for text in ('--no-such-flag', '--sync-bnn', '--scre-thr',
                 'monodgp_nowhere.py', 'tools/misc/nowhere.py',
                 'docs/nowhere.md'):
        assert sum(text in line for line in found) == 1, (text, found)
