"""What --force may replace, and the modes of what shoal writes (issue 21).

--force replaces a regular file or a folder shoal wrote, never a folder in a file's place,
a device (``/dev/full``), a pipe or a symbolic link; output gets the mode the umask gives.
"""

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from shoal.errors import ScenarioError
from shoal.output.io import check_new_file, staged_folder

SHOAL = [sys.executable, "-m", "shoal.cli"]


def shoal(*args, cwd, umask=None):
    return subprocess.run(
        [*SHOAL, *args],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=cwd,
        preexec_fn=None if umask is None else (lambda: os.umask(umask)),
    )


def _one_line_exit_2(proc, key):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}"), lines


@pytest.mark.parametrize("command", ["init", "plot"])
def test_force_onto_a_folder_is_refused_and_the_folder_kept(tmp_path, command):
    folder = tmp_path / ("kept.toml" if command == "init" else "kept.png")
    folder.mkdir()
    (folder / "mine.txt").write_text("the user's")
    args = (
        ["init", str(folder)]
        if command == "init"
        else ["design", "paper-sim1", "--plot", str(folder)]
    )
    proc = shoal(*args, "--force", cwd=tmp_path)
    _one_line_exit_2(proc, "target" if command == "init" else "--plot")
    assert "is a folder" in proc.stderr
    assert (folder / "mine.txt").read_text() == "the user's"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs a character device")
def test_force_never_replaces_a_device(tmp_path):
    # a device named as the --fit file: before the fix it became a regular file (exit 0)
    device = Path("/dev/full")
    with pytest.raises(ScenarioError, match="not a regular file"):
        check_new_file(device, True, "--fit")
    assert stat.S_ISCHR(os.stat(device).st_mode)


def test_force_never_replaces_a_symbolic_link(tmp_path):
    target = tmp_path / "real.toml"
    target.write_text("# the user's\n")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    proc = shoal("init", str(link), "--force", cwd=tmp_path)
    _one_line_exit_2(proc, "target")
    assert link.is_symlink() and target.read_text() == "# the user's\n"


def test_force_replaces_a_regular_file(tmp_path):
    target = tmp_path / "mine.toml"
    target.write_text("old\n")
    assert shoal("init", str(target), cwd=tmp_path).returncode == 2  # no --force: kept
    assert target.read_text() == "old\n"
    proc = shoal("init", str(target), "--force", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "[topology]" in target.read_text()


def test_a_folder_that_cannot_be_written_is_refused_up_front(tmp_path, monkeypatch):
    # a read-only file system answers access(W_OK) with EROFS; root passes permission bits,
    # so the refusal is driven through os.access itself (the call shoal makes)
    real = os.access
    monkeypatch.setattr(
        os, "access", lambda p, mode: False if Path(p) == tmp_path else real(p, mode)
    )
    with pytest.raises(ScenarioError, match="cannot write in"):
        check_new_file(tmp_path / "s.toml", False, "target")
    with (
        pytest.raises(ScenarioError, match="cannot write in"),
        staged_folder(tmp_path / "out", False),
    ):
        pass
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_output_folders_and_files_take_the_mode_the_umask_gives(tmp_path, umask):
    # the staged folder is mkdtemp's 0700; the rename kept it whatever the umask
    out = tmp_path / "figs"
    old = os.umask(umask)
    try:
        with staged_folder(out, force=False) as stage:
            (stage / "a.txt").write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
    init = tmp_path / "s.toml"
    assert shoal("init", str(init), cwd=tmp_path, umask=umask).returncode == 0
    assert stat.S_IMODE(init.stat().st_mode) == 0o666 & ~umask
