# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Run a Python script as its command line does, forked from a process that
has imported the framework already.

Importing torch, mmcv, mmdet and mmdet3d is most of what a short tool run
costs. One server process (this file run as a script) imports them once,
and nothing of the plugin, then forks a child per run. The child takes the
run's arguments and working directory, has its standard streams sent to
files, reseeds Python's and numpy's global generators (a fresh interpreter
seeds them from the OS) and runs the script as ``__main__``: the script's
own imports, its output and its exit status are its own, and a crash ends
only the child. Runs that ask for anything else (another environment, a
timeout, input) start a fresh interpreter, as does every run when
``MONODGP_TEST_FORK=0`` is set or the server cannot start.
"""
import atexit
import json
import os
import os.path as osp
import subprocess
import sys
import tempfile

#: What the server imports before it forks: the framework, not the plugin.
FRAMEWORK = ('numpy', 'cv2', 'torch', 'torchvision', 'mmengine',
             'mmengine.runner', 'mmcv', 'mmcv.ops', 'mmdet', 'mmdet.models',
             'mmdet3d', 'mmdet3d.models', 'mmdet3d.datasets',
             'mmdet3d.evaluation', 'mmdet3d.structures')

_server = None  # the server's Popen, or False once it failed to start
_server_log = None  # the file of the server's own stderr


def run_script(script, *args, cwd=None, check=False, **kwargs):
    """``subprocess.run([sys.executable, script, *args], cwd=cwd,
    capture_output=True, text=True)``, forked from the server when the
    run asks for nothing else.

    Returns:
        subprocess.CompletedProcess: ``returncode`` and the text of
        ``stdout`` / ``stderr``.
    """
    argv = [sys.executable, str(script), *map(str, args)]
    server = None if kwargs else _get_server()
    if server is None:
        kwargs.setdefault('capture_output', True)
        kwargs.setdefault('text', True)
        return subprocess.run(argv, cwd=cwd, check=check, **kwargs)
    cwd = osp.abspath(cwd or os.getcwd())
    with tempfile.TemporaryDirectory() as tmp:
        out, err = osp.join(tmp, 'stdout'), osp.join(tmp, 'stderr')
        request = dict(argv=argv, cwd=cwd, env=dict(os.environ), out=out,
                       err=err)
        server.stdin.write(json.dumps(request) + '\n')
        server.stdin.flush()
        reply = server.stdout.readline()
        if not reply:
            raise RuntimeError(
                f'the script server ended (its stderr: {_server_log})')
        returncode = json.loads(reply)['returncode']
        with open(out) as f_out, open(err) as f_err:
            done = subprocess.CompletedProcess(argv, returncode, f_out.read(),
                                               f_err.read())
    if check:
        done.check_returncode()
    return done


def _get_server():
    global _server, _server_log
    if _server is None:
        _server = False
        if os.environ.get('MONODGP_TEST_FORK', '1') != '0' and hasattr(
                os, 'fork'):
            # its own stderr (warnings at import) to a file: a pipe nobody
            # reads would fill up
            fd, _server_log = tempfile.mkstemp(suffix='.log')
            proc = subprocess.Popen([sys.executable, osp.abspath(__file__)],
                                    stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE,
                                    stderr=fd,
                                    text=True)
            os.close(fd)
            if proc.stdout.readline().strip() == 'ready':
                _server = proc
                atexit.register(proc.stdin.close)
            else:
                proc.kill()
    return _server or None


def _serve():
    """Import the framework, then fork and run one script per request line
    on stdin; write each run's exit status as a line on stdout."""
    import importlib
    for name in FRAMEWORK:
        try:
            importlib.import_module(name)
        except Exception:  # the script's own import will show the error
            pass
    replies = os.fdopen(os.dup(1), 'w')
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # only replies on stdout
    replies.write('ready\n')
    replies.flush()
    for line in sys.stdin:
        request = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            try:
                replies.close()
                _run_child(**request)
            finally:  # never back into this loop
                os._exit(1)
        _, status = os.waitpid(pid, 0)
        replies.write(
            json.dumps(dict(returncode=os.waitstatus_to_exitcode(status))) +
            '\n')
        replies.flush()


def _run_child(argv, cwd, env, out, err):
    """In the forked child: become ``python SCRIPT ARGS`` and exit."""
    import random
    import runpy
    import threading
    import traceback
    os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
    os.dup2(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 1)
    os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 2)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    script = osp.join(cwd, argv[1])
    sys.argv = argv[1:]
    sys.path[0] = osp.dirname(osp.realpath(script))
    random.seed()
    if 'numpy' in sys.modules:
        sys.modules['numpy'].random.seed()
    code = 0
    try:
        runpy.run_path(script, run_name='__main__')
    except SystemExit as exc:
        code = exc.code
    except BaseException:
        traceback.print_exc()
        code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    try:
        threading._shutdown()  # join non-daemon threads, as at exit
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


if __name__ == '__main__':
    _serve()
