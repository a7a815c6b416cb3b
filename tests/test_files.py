"""The one atomic-replace helper: the target is the old or the new file, never a half."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from usblkit._files import public_mode, replacing


def test_replacing_renames_a_finished_file_with_the_umask_mode(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old", encoding="utf-8")
    old_mask = os.umask(0o027)
    try:
        with replacing(target) as tmp:
            assert Path(tmp).parent == tmp_path
            assert Path(tmp).name.startswith(".out.txt.")
            Path(tmp).write_text("new", encoding="utf-8")
            assert target.read_text(encoding="utf-8") == "old"  # untouched until the rename
        assert stat.S_IMODE(target.stat().st_mode) == 0o640 == public_mode()
    finally:
        os.umask(old_mask)
    assert target.read_text(encoding="utf-8") == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_replacing_leaves_the_target_and_no_temporary_file_after_an_error(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old", encoding="utf-8")

    def interrupted_write() -> None:
        with replacing(target, suffix=".txt") as tmp:
            Path(tmp).write_text("half", encoding="utf-8")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        interrupted_write()
    assert target.read_text(encoding="utf-8") == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_replacing_private_keeps_tempfiles_mode(tmp_path: Path) -> None:
    target = tmp_path / "record.json"
    with replacing(target, prefix="record.json.", public=False) as tmp:
        Path(tmp).write_text("{}", encoding="utf-8")
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
