"""Every command that README.md and docs/ show works as written: each shell block's commands are read off the pages
and checked the quick way its kind allows. A script's command line is parsed and checked by the script's own
rules (no training); a benchmark.sh command is run with --dry-run (it prints its runs, runs nothing); a tool or the
results script answers --help; the install and lint lines name files that exist; the test commands select tests.
A command of no known kind fails the test, so a page cannot show one that nothing checks."""

import glob
import os
import re
import shlex
import subprocess
import sys

import pytest
from conftest import ROOT, check_args, load_script

PAGES = ["README.md", *sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "*.md")))]


def commands_of(page: str) -> list:
    """The commands of a page's bash blocks: one per line, continuation lines joined, comments dropped."""
    with open(os.path.join(ROOT, page)) as f:
        text = f.read()
    found = []
    for block in re.findall(r"```(?:bash|sh)\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            command = re.split(r"\s+#\s", line.strip(), maxsplit=1)[0].strip()
            if command:
                found.append(command)
    return found


COMMANDS = [pytest.param(page, command, id=f"{page}: {command[:60]}") for page in PAGES for command in commands_of(page)]


def heading_anchors(path: str) -> set:
    """The anchors GitHub gives a Markdown page's headings: lower case, punctuation dropped, spaces as hyphens."""
    with open(path) as f:
        headings = re.findall(r"^#+ (.+)$", re.sub(r"```.*?```", "", f.read(), flags=re.S), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def test_the_pages_show_commands_and_link_to_pages_and_headings_that_exist():
    assert len(COMMANDS) >= 30
    for page in PAGES:
        with open(os.path.join(ROOT, page)) as f:
            text = f.read()
        for target, anchor in re.findall(r"\]\(([^)#]*)(?:#([^)]*))?\)", text):
            if not target.startswith("http"):
                path = os.path.normpath(os.path.join(ROOT, os.path.dirname(page), target or os.path.basename(page)))
                assert os.path.exists(path), f"{page} links to {target}, which does not exist"
                if anchor and path.endswith(".md"):
                    assert anchor in heading_anchors(path), f"{page} links to {target}#{anchor}: no such heading"


def check_script_command(argv: list):
    """python oprl_cleanrl/<script>.py ...: the flags parse and pass the script's checks."""
    import tyro

    script = os.path.splitext(os.path.basename(argv[1]))[0]
    m = load_script(script)
    args = tyro.cli(m.Args, args=argv[2:])
    if not args.load_model:  # a saved model's path is the reader's own run folder
        check_args(m, args)


def dry_run(argv: list, tmp_path):
    """./benchmark.sh ...: --dry-run, in a scratch runs folder unless the command names one."""
    options, extra = (argv[1:], []) if "--" not in argv else (argv[1 : argv.index("--")], argv[argv.index("--") :])
    env = dict(os.environ)
    if "--slurm" in options:  # the reader's cluster, not this machine's: a stand-in sinfo with 64-CPU nodes in any partition
        fake = tmp_path / "bin"
        fake.mkdir()
        (fake / "sinfo").write_text("#!/bin/sh\necho 64\n")
        (fake / "sinfo").chmod(0o755)
        env["PATH"] = f"{fake}{os.pathsep}{env['PATH']}"
    if "--help" not in options:
        options = [*options, "--dry-run"] + ([] if "--runs-dir" in options else ["--runs-dir", str(tmp_path)])
    result = subprocess.run(["bash", "benchmark.sh", *options, *extra], cwd=ROOT, capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert "Usage" in result.stdout if "--help" in options else "benchmark.sh: preset" in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize("page, command", COMMANDS)
def test_every_command_on_the_pages_works_as_written(page, command, tmp_path):
    steps = [shlex.split(part) for part in command.split(" && ")]
    for argv in steps:
        head = argv[0]
        if head == "python" and argv[1].startswith("oprl_cleanrl/") and argv[1] != "oprl_cleanrl/results.py":
            check_script_command(argv)
        elif head == "./benchmark.sh":
            dry_run(argv, tmp_path)
        elif argv[1:] == ["tools/check_python.py"]:  # the install line's first step: this Python is one it runs on
            result = subprocess.run([sys.executable, argv[1]], cwd=ROOT, capture_output=True, text=True)
            assert result.returncode == 0, result.stderr
        elif head == "python" and argv[1] in ("oprl_cleanrl/results.py", *glob.glob("tools/*.py", root_dir=ROOT)):
            result = subprocess.run([sys.executable, argv[1], "--help"], cwd=ROOT, capture_output=True, text=True)
            assert result.returncode == 0 and "usage" in result.stdout.lower(), result.stderr
            for folder in (a for a in argv[2:] if a.startswith("results/") and a.endswith("/runs")):
                assert os.path.isdir(os.path.join(ROOT, folder)), folder
        elif head == "python" and argv[1:3] == ["-m", "pytest"]:
            marker = argv[argv.index("-m", 3) + 1] if "-m" in argv[3:] else None
            if marker:  # the tier selects some tests, not all
                selected = subprocess.run([sys.executable, "-m", "pytest", "--co", "-q", "-p", "no:randomly", "tests",
                                           "-m", marker], cwd=ROOT, capture_output=True, text=True)  # fmt: skip
                assert selected.returncode == 0 and " deselected" in selected.stdout, selected.stdout[-2000:]
        elif head in ("pip", "python3", "source", "ruff"):  # install and lint: the files they name exist
            for name in (a for a in argv if a.endswith((".txt", ".py")) or a.startswith(".venv/")):
                assert os.path.exists(os.path.join(ROOT, name)) or name.startswith(".venv"), name
        else:
            pytest.fail(f"{page}: no check knows the command {command!r}; add its kind to this test")
