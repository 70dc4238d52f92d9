"""Fixtures of the hard cases (tests/hard): places that fail as a hostile user's machine fails.

* ``mount_tmpfs(name, size, readonly)``: a real tmpfs mounted in the test's tmp_path (a disk that fills up,
  a read-only file system; root is not stopped by permission bits, so a read-only mount is the one honest
  way to refuse a write to root). Skips where mounting is not allowed (no CAP_SYS_ADMIN).
* ``full_folder``: a 600 kB tmpfs filled to 4 kB of free space (less than any result file).
* ``readonly_folder``: a folder that refuses new files (a read-only tmpfs as root, mode 0555 otherwise).

Nothing here is global: the fixtures are used by name in this folder only.
"""
from __future__ import annotations

import os
import subprocess

import pytest

FREE_LEFT = 4 * 1024     # bytes left on the full disk: room for temporary names, not for a result file


@pytest.fixture
def mount_tmpfs(tmp_path):
    mounted = []

    def mount(name: str, size: str = "600k", readonly: bool = False):
        path = tmp_path / name
        path.mkdir()
        opts = f"size={size}" + (",ro" if readonly else "")
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True,
                              text=True)
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs (root with CAP_SYS_ADMIN needed): {proc.stderr.strip()}")
        mounted.append(path)
        return path

    yield mount
    for path in reversed(mounted):
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture
def full_folder(mount_tmpfs):
    """A folder on a 600 kB tmpfs with FREE_LEFT bytes free (smaller than the bar's result file, 14 kB)."""
    path = mount_tmpfs("full")
    filler = path / "filler"
    with open(filler, "wb") as fh:
        try:
            fh.write(b"\0" * (1 << 20))      # more than the disk holds: stops at full
        except OSError:
            pass
    os.truncate(filler, max(0, os.path.getsize(filler) - FREE_LEFT))
    return path


@pytest.fixture
def readonly_folder(tmp_path, mount_tmpfs):
    """A folder in which no new file can be created, by root or anyone."""
    if os.geteuid() == 0:
        yield mount_tmpfs("readonly", size="64k", readonly=True)
        return
    path = tmp_path / "readonly"
    path.mkdir()
    path.chmod(0o555)
    yield path
    path.chmod(0o755)


def litter(folder) -> list[str]:
    """Temporary names nomo left in ``folder`` (recursively)."""
    out = []
    for root, dirs, files in os.walk(folder):
        out += [os.path.join(root, n) for n in dirs + files if n.startswith((".nomo-", ".nomo~")) or "~nomo" in n]
    return out
