"""Debian's Chromium under Playwright, as the browser tests and the frame benchmark launch it.

Playwright's own browser download cannot reach its server from these machines: the system's
``chromium`` is launched instead (``executable_path``), with the switches measured to work under
SwiftShader (software WebGL) on a machine without a GPU.
"""

from __future__ import annotations

import shutil
from typing import Any

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
]


def find_chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def launch(playwright: Any) -> Any:
    """A headless Chromium (Debian's) from a started ``sync_playwright()``."""
    path = find_chromium()
    if path is None:
        raise RuntimeError("no chromium on PATH (apt-get install chromium)")
    return playwright.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS)
