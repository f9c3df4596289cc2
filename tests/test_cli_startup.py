"""`unibyd`'s start: the command list without torch or MuJoCo, each command's summary from its own
config, and output piped into a reader that stops early."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys

import pytest

from unibyd.cli import COMMANDS, SUBCOMMANDS, command, summary

HEAVY = ("torch", "mujoco", "scipy", "matplotlib", "warp", "ray", "trimesh", "imageio")

LOADED = "import sys; print('loaded:' + ','.join(m for m in {heavy!r} if m in sys.modules))"


def _python(code: str, **kwargs: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, **kwargs)  # type: ignore[call-overload]


def test_importing_the_cli_loads_no_heavy_library() -> None:
    proc = _python("import unibyd.cli\n" + LOADED.format(heavy=HEAVY))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "loaded:"


def test_the_command_list_names_every_command_and_loads_no_heavy_library() -> None:
    code = "from unibyd.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit as e:\n    assert e.code == 0\n"
    proc = _python(code + LOADED.format(heavy=HEAVY), env={**os.environ, "COLUMNS": "400"})
    assert proc.returncode == 0, proc.stderr
    *help_lines, loaded = proc.stdout.rstrip("\n").split("\n")
    assert loaded == "loaded:"
    text = " ".join(" ".join(help_lines).split())
    for name, (module, cls) in COMMANDS.items():
        assert f"{name} {summary(module, cls)}" in text.replace("• ", ""), name


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_summary_is_its_configs_docstring(name: str) -> None:
    """What the list says of a command (read from the source) is what the command's own help says."""
    cls = command(*COMMANDS[name])
    first = inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0]
    assert summary(*COMMANDS[name]) == " ".join(first.split()) != ""
    assert callable(getattr(cls, "run", None))


def test_the_two_word_commands_resolve() -> None:
    for (first, _), (module, cls) in SUBCOMMANDS.items():
        assert first in COMMANDS and callable(getattr(command(module, cls), "run", None))


def test_a_closed_pipe_ends_the_command_quietly() -> None:
    """`unibyd hands show HAND --json | head`: the reader gone, no BrokenPipeError traceback."""
    read, write = os.pipe()
    os.close(read)  # the reader has already stopped: every write fails
    try:
        proc = subprocess.run([sys.executable, "-c", "from unibyd.cli import main; main(['hands', 'show', "
                               "'parallel_gripper', '--json'])"], stdout=write, stderr=subprocess.PIPE,
                              text=True, timeout=120)  # fmt: skip
    finally:
        os.close(write)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
