"""The converter registry: clear errors for unknown datasets and a missing or incomplete MANO folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from unibyd.errors import DemoError
from unibyd.human.convert import CONVERTERS, Converter, check_mano_dir, convert


def test_mano_folder_checks(tmp_path: Path) -> None:
    with pytest.raises(DemoError, match=r"needs the MANO hand model: download it from https://mano\.is\.tue\.mpg\.de"):
        check_mano_dir(None)
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(b"")
    with pytest.raises(DemoError, match=r"lacks MANO_LEFT\.pkl"):
        check_mano_dir(tmp_path)
    (tmp_path / "MANO_LEFT.pkl").write_bytes(b"")
    assert check_mano_dir(tmp_path) == tmp_path


def test_registry_runs_a_converter_after_the_mano_check(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[Path, Path, Path | None]] = []

    def run(source: Path, out: Path, mano: Path | None) -> list[Path]:
        calls.append((source, out, mano))
        return [out / "a.npz"]

    monkeypatch.setitem(CONVERTERS, "toy", Converter("toy", "a test converter", True, run))
    with pytest.raises(DemoError, match="needs the MANO hand model"):
        convert("toy", tmp_path, tmp_path / "out")
    assert not calls
    for name in ("MANO_RIGHT.pkl", "MANO_LEFT.pkl"):
        (tmp_path / name).write_bytes(b"")
    assert convert("toy", tmp_path, tmp_path / "out", tmp_path) == [tmp_path / "out" / "a.npz"]
    with pytest.raises(DemoError, match="no converter for dataset 'oakink2'; available: arctic, toy"):
        convert("oakink2", tmp_path, tmp_path)
