"""Headless Chromium: find it, dump a page's DOM after load, take a screenshot."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["find_chromium", "chromium_dump_dom", "chromium_screenshot"]

log = logging.getLogger(__name__)


def find_chromium() -> str | None:
    """Path of a Chromium executable (``/usr/bin/chromium`` or on PATH), or None."""
    if Path("/usr/bin/chromium").is_file() and os.access("/usr/bin/chromium", os.X_OK):
        return "/usr/bin/chromium"
    for name in ("chromium", "chromium-browser", "chrome-headless-shell"):
        p = shutil.which(name)
        if p:
            return p
    return None


def _chromium(args: list[str], page: Path, timeout: float) -> subprocess.CompletedProcess:
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no Chromium found (/usr/bin/chromium or chromium on PATH)")
    with tempfile.TemporaryDirectory(prefix="foldq-chromium-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--hide-scrollbars",
               f"--user-data-dir={profile}", *args, Path(page).resolve().as_uri()]
        log.info("chromium: %s", " ".join(cmd))
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              check=True)


def chromium_dump_dom(page: Path, timeout: float = 60.0) -> str:
    """The DOM of ``page`` after load (and after :data:`IMAGES_SCRIPT` ran), as HTML."""
    return _chromium(["--virtual-time-budget=5000", "--dump-dom"], page, timeout).stdout


def chromium_screenshot(page: Path, png: Path, width: int = 1200, height: int = 3000,
                        timeout: float = 60.0) -> Path:
    """Screenshot of the top ``width`` x ``height`` px of ``page`` to ``png``."""
    png = Path(png).resolve()
    _chromium([f"--screenshot={png}", f"--window-size={width},{height}",
               "--virtual-time-budget=5000"], page, timeout)
    if not png.is_file() or png.stat().st_size == 0:
        raise RuntimeError(f"chromium wrote no screenshot to {png}")
    return png
