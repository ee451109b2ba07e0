"""A script run as its own process, as `python oprl_cleanrl/<script>.py ...` runs it, without paying the import of
torch and its compiler stack (torch._dynamo, which torch.optim imports) again each time: about 5 s of CPU a
process, most of what a short run costs. The processes are forked from a server process that imported those once
(multiprocessing's forkserver) and that has run nothing; the child then runs the script as `__main__`, with its
own argv, working directory, stdout and stderr, exit code and signals. A test of what `python` itself does with
a script (the command line, a copy of a script in another folder, what the interpreter prints at its exit) starts
the real interpreter instead (conftest.run_script(..., interpreter=True)). One difference remains: the children
of one server share its seed of Python's string hashes, where new interpreters draw one each; no number of the
scripts depends on it (no set of strings is iterated), and tools/check_same_numbers.py compares real interpreters."""

from __future__ import annotations

import multiprocessing as mp
import os
import runpy
import signal
import subprocess
import sys
import tempfile

# not mujoco: it picks its rendering backend from MUJOCO_GL when imported, which a script sets for its videos
PRELOAD = ["numpy", "torch", "torch._dynamo", "torch.utils.tensorboard", "tyro"]
_context = None


def context():
    global _context
    if _context is None:
        _context = mp.get_context("forkserver")
        _context.set_forkserver_preload(PRELOAD)
    return _context


def run_as_main(path: str, argv: list, cwd: str, environ: dict, stdout_path: str, stderr_path: str):
    """In the forked child: what `python path *argv` does before and while it runs the script."""
    os.environ.clear()
    os.environ.update(environ)  # the test's environment now, not the server's at its start
    os.chdir(cwd)
    for fd, name in ((1, stdout_path), (2, stderr_path)):
        out = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(out, fd)
        os.close(out)
    sys.stdin = open(os.devnull)
    sys.argv = [path, *argv]
    sys.path.insert(0, os.path.dirname(path))  # python puts the script's folder first
    try:
        runpy.run_path(path, run_name="__main__")
    finally:
        sys.stdout.flush()
        sys.stderr.flush()


class ScriptProcess:
    """The subset of subprocess.Popen the tests use (pid, poll, wait, send_signal, kill, communicate,
    returncode), for a script run by run_as_main; stdout and stderr are text."""

    def __init__(self, path: str, argv: list, cwd: str):
        self.folder = tempfile.mkdtemp(prefix="script_process_")
        self.out_path, self.err_path = os.path.join(self.folder, "stdout"), os.path.join(self.folder, "stderr")
        self.args = [sys.executable, path, *argv]
        self.process = context().Process(
            target=run_as_main, args=(path, list(argv), cwd, dict(os.environ), self.out_path, self.err_path)
        )
        self.process.start()
        self.pid = self.process.pid
        self.returncode = None

    def poll(self):
        if self.returncode is None and not self.process.is_alive():
            self.process.join()
            self.returncode = self.process.exitcode
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        self.process.join(timeout)
        if self.poll() is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig: int):
        if self.poll() is None:
            os.kill(self.pid, sig)

    def kill(self):
        self.send_signal(signal.SIGKILL)

    def communicate(self, timeout: float | None = None) -> tuple:
        self.wait(timeout)
        texts = []
        for name in (self.out_path, self.err_path):
            with open(name, errors="replace") as f:
                texts.append(f.read())
            os.remove(name)
        os.rmdir(self.folder)
        return tuple(texts)


def run(p: ScriptProcess, timeout: float) -> subprocess.CompletedProcess:
    """subprocess.run(..., capture_output=True, text=True, timeout=timeout) for a started ScriptProcess."""
    try:
        stdout, stderr = p.communicate(timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()  # reaps it and removes its output files
        raise
    return subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
