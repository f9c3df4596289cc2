"""Every option of every command says what it is, and the help says what the defaults are."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import textwrap
import typing

import pytest

from unibyd.cli import COMMANDS, SUBCOMMANDS, command, main


def _documented(cls: type) -> set[str]:
    """The fields of dataclass `cls` followed by a docstring in its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef)).body
    return {a.target.id for a, b in itertools.pairwise(body)
            if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
            and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)}  # fmt: skip


def _nested(hint: object) -> list[type]:
    """The project's dataclasses inside a type hint (unions, Annotated, tuples)."""
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return [hint] if hint.__module__.startswith("unibyd") else []
    return [c for arg in typing.get_args(hint) for c in _nested(arg)]


def _undocumented() -> list[str]:
    seen: set[type] = set()
    missing: list[str] = []
    todo = [command(*where) for where in [*COMMANDS.values(), *SUBCOMMANDS.values()]]
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.add(cls)
        hints = typing.get_type_hints(cls, include_extras=True)
        documented = set().union(*(_documented(c) for c in cls.__mro__ if dataclasses.is_dataclass(c)))
        for f in dataclasses.fields(cls):
            inner = _nested(hints[f.name])
            if not inner and f.name not in documented:
                missing.append(f"{cls.__module__}.{cls.__qualname__}.{f.name}")
            todo += inner
    return sorted(missing)


def test_every_option_has_a_description() -> None:
    assert _undocumented() == []


@pytest.mark.parametrize(("cmd", "wanted", "unwanted"), [
    (["retarget"], ["unibyd retarget show", "--cache, --no-cache", "(default: 30.0)"], ["--no-no-cache"]),
    (["bench"], ["unibyd bench report", "unibyd bench methods"], []),
    (["replay"], ["support_gains", "the paper's 10 and 3"], ["(the paper's values)"]),
])  # fmt: skip
def test_the_help_says_what_a_user_needs(cmd: list[str], wanted: list[str], unwanted: list[str],
                                         capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.setenv("COLUMNS", "400")
    with pytest.raises(SystemExit) as exc:
        main([*cmd, "--help"])
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())
    assert exc.value.code == 0
    assert [w for w in wanted if w not in text] == [] and [u for u in unwanted if u in text] == []


def test_a_setting_has_one_flag_across_commands() -> None:
    """`unibyd train` takes `--max-epochs`, `--max-minutes` and `--sim` as `bench`, `eval` and `replay`
    spell them, beside its own `--train.` names."""
    import tyro

    from unibyd.bench.cli import Bench
    from unibyd.rl.cli import Train

    short = tyro.cli(Train, args=["--demo", "d.npz", "--max-epochs", "3", "--max-minutes", "2.5", "--sim", "warp"])
    long = tyro.cli(Train, args=["--demo", "d.npz", "--train.max-epochs", "3", "--train.max-minutes", "2.5",
                                 "--train.sim", "warp"])  # fmt: skip
    assert (short.train.max_epochs, short.train.max_minutes, short.train.sim) == (3, 2.5, "warp")
    assert short == long
    bench = tyro.cli(Bench, args=["--max-epochs", "3", "--max-minutes", "2.5"])
    assert (bench.max_epochs, bench.max_minutes) == (3, 2.5)
