"""The README as a newcomer uses it: small, its links alive, every command in it valid, the cheap ones run.

Commands are taken from the README's ``sh`` blocks and its inline code
(``pvcell ...``), outside the claims block that ``make report`` writes.  Every
one must parse and, for ``pvcell run``, resolve its parameters; the ``sh``
blocks' commands run as written, in a fresh folder, and exit with the code
their comment states (``# exit N``; 0 otherwise).  ``pvcell report`` is left to
``tests/comparisons/test_report.py``, which builds the same quick report.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from comparisons.reporting import CLAIMS_END, CLAIMS_START

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _text_outside_claims() -> str:
    text = README.read_text()
    return text.split(CLAIMS_START)[0] + text.split(CLAIMS_END)[1]


def shell_commands() -> list[tuple[str, int]]:
    """``(command, expected exit code)`` for every line of the README's ``sh`` blocks."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", _text_outside_claims(), flags=re.S):
        for line in block.splitlines():
            command, _, comment = line.partition("#")
            if command.strip():
                code = re.match(r"\s*exit (\d)", comment)
                commands.append((command.strip(), int(code.group(1)) if code else 0))
    return commands


def inline_commands() -> list[str]:
    """Inline ``pvcell ...`` spans that are commands (prose names a bare "`pvcell run`" too)."""
    spans = re.findall(r"`(pvcell [^`]+)`", _text_outside_claims())
    return [s for s in spans if len(shlex.split(s)) > 2 or s == "pvcell scenes"]


def test_readme_is_under_12_kb_and_holds_the_claims_table():
    assert README.stat().st_size <= 12 * 1024
    text = README.read_text()
    assert text.count(CLAIMS_START) == 1 and text.count(CLAIMS_END) == 1
    block = text.split(CLAIMS_START)[1].split(CLAIMS_END)[0]
    assert "| Fig. 3a |" in block and "**holds" in block


def test_every_local_link_and_picture_of_the_readme_exists():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README.read_text())
    local = [link for link in links if "://" not in link]
    assert any(link.endswith(".png") for link in local) and any(link.startswith("docs/") for link in local)
    for link in local:
        assert (ROOT / link).exists(), link
        if link.endswith(".png"):
            assert (ROOT / link).stat().st_size > 10_000, link  # a real picture, not a placeholder


def test_every_pvcell_command_of_the_readme_parses_and_resolves():
    from comparisons.cli import _parser
    from comparisons.params import parse_assignments, resolve
    import comparisons.scenes  # noqa: F401  (registers the scenes, as the CLI's main does)
    from comparisons.registry import SCENES

    commands = [c for c, _ in shell_commands() if c.startswith("pvcell ")] + inline_commands()
    assert len(commands) >= 10  # the extraction found the README's commands
    for command in commands:
        args = _parser().parse_args(shlex.split(command)[1:])
        if args.command == "run" and "narrow_width=50" not in command:  # that one is the exit-2 example
            scene = SCENES[args.scene]
            method = args.method or next(iter(scene.methods))
            resolve(scene.params, method, {}, parse_assignments(args.assignments), scene=scene.name)


def _pvcell() -> list[str]:
    script = Path(sys.executable).parent / "pvcell"
    return [str(script)] if script.exists() else [sys.executable, "-m", "comparisons.cli"]


CHEAP = [(c, code) for c, code in shell_commands() if c.startswith("pvcell ") and not c.startswith("pvcell report")]


def test_the_readme_has_cheap_commands_to_run():
    assert {shlex.split(c)[1] for c, _ in CHEAP} >= {"scenes", "run", "sweep", "bench"}
    assert any(code == 1 for _, code in CHEAP) and any(code == 2 for _, code in CHEAP)


@pytest.mark.parametrize("command,code", CHEAP, ids=[c for c, _ in CHEAP])
def test_readme_command_runs_as_written(command, code, tmp_path):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(_pvcell() + shlex.split(command)[1:], cwd=tmp_path, capture_output=True, text=True,
                          env=env, timeout=600)
    assert done.returncode == code, (done.stdout[-1000:], done.stderr[-1000:])
    if code == 0:
        assert done.stdout.strip()
    else:
        assert done.stderr.strip().splitlines()[-1].startswith("pvcell: ")  # after any progress bar
    out = re.search(r"--out (\S+)", command)
    if code == 0 and out:
        assert any((tmp_path / out.group(1)).iterdir())
