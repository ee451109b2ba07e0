"""Python 3.10 and 3.11 (the paper's stack) give the same numbers; a Python of neither stack is refused in one line.

The cross-version tests need a second interpreter with the requirements installed: OPRL_OTHER_PYTHON names it
(.ci/run makes a Python 3.11 environment and sets it); without it they are skipped, and say so."""

import glob
import os
import subprocess
import sys

import pytest
from conftest import ROOT, SCRIPTS_DIR

OTHER = os.environ.get("OPRL_OTHER_PYTHON", "")
needs_other = pytest.mark.skipif(
    not (OTHER and os.path.exists(OTHER)),
    reason="OPRL_OTHER_PYTHON (a Python 3.11 or 3.10 with the requirements installed) is not set; .ci/run sets it",
)


def version_of(python: str) -> tuple:
    out = subprocess.run([python, "-c", "import sys; print(*sys.version_info[:2])"], capture_output=True, text=True)
    return tuple(int(x) for x in out.stdout.split())


@needs_other
def test_the_other_python_is_the_other_supported_version():
    assert {version_of(OTHER), sys.version_info[:2]} == {(3, 10), (3, 11)}


@needs_other
def test_safety_gymnasium_needs_the_packages_import_on_3_11_and_imports_with_it():
    python_311 = OTHER if version_of(OTHER) == (3, 11) else sys.executable
    plain = subprocess.run([python_311, "-c", "import safety_gymnasium"], capture_output=True, text=True)
    assert plain.returncode != 0 and "mutable default" in plain.stderr  # Python 3.11's dataclass rule
    code = "from benchmark.mends import import_safety_gymnasium; import_safety_gymnasium(); import safety_gymnasium"
    patched = subprocess.run([python_311, "-c", code], capture_output=True, text=True, cwd=SCRIPTS_DIR)
    assert patched.returncode == 0, patched.stderr


@needs_other
def test_runs_and_env_numbers_are_the_same_on_3_10_and_3_11():
    """tools/check_python_versions.py: fixed action sequences on six envs, fast and stock, and short sac.py and ppo.py
    runs, hashed on each interpreter."""
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", "check_python_versions.py"), "--other", OTHER],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=ROOT,
    )
    assert result.returncode == 0 and "all the same" in result.stdout, result.stdout + result.stderr


def other_pythons() -> list:
    """Interpreters of versions this project does not run on, where pyenv has them (3.9, 3.8, ...)."""
    found = glob.glob(os.path.expanduser("~/.pyenv/versions/3.[7-9].*/bin/python"))
    return sorted(found)[-1:]


@pytest.mark.parametrize("python", other_pythons() or [pytest.param(None, marks=pytest.mark.skip("no Python 3.7-3.9"))])
def test_an_unsupported_python_is_told_in_one_line(python):
    """The README's install line runs tools/check_python.py before pip; the package makes the same check on import."""
    result = subprocess.run([python, os.path.join(ROOT, "tools", "check_python.py")], capture_output=True, text=True)
    assert result.returncode == 1
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: oprl_cleanrl runs on Python 3.10, 3.11, 3.12, 3.13, not 3.") and "stacks" in line
    code = "from benchmark.mends import import_safety_gymnasium; import_safety_gymnasium()"
    result = subprocess.run([python, "-c", code], capture_output=True, text=True, cwd=SCRIPTS_DIR)
    assert result.returncode == 1 and result.stderr.strip().splitlines() == [line]
