"""System packages some tests need beyond pip, and what a test does when one is missing.

``scripts/install_test_deps.sh`` (part of the README's test command) installs them. Where it
could not, a test that needs one is skipped with the reason and the command to fix it, except
under ``CI=true``, where a missing dependency is a failure: CI must run every test.
"""

from __future__ import annotations

import ctypes.util
import glob
import os
import shutil

import pytest

INSTALL = "bash scripts/install_test_deps.sh (or: sudo apt-get install -y {pkgs})"


def require(problem: str | None, pkgs: str) -> None:
    """Skip (fail under CI) the calling test when ``problem`` names a missing dependency."""
    if problem is None:
        return
    msg = f"{problem}; install it with: {INSTALL.format(pkgs=pkgs)}"
    if os.environ.get("CI") == "true":
        pytest.fail(msg)
    pytest.skip(msg)


def vulkan_on_cpu() -> str | None:
    """Why the Rerun viewer cannot render here, or None."""
    if ctypes.util.find_library("vulkan") is None:
        return "no Vulkan loader (libvulkan.so.1)"
    icds = glob.glob("/usr/share/vulkan/icd.d/lvp_icd*.json") + glob.glob(
        "/etc/vulkan/icd.d/lvp_icd*.json")
    if not icds:
        return "no Vulkan CPU driver (lavapipe, lvp_icd*.json)"
    return None


def chromium() -> str | None:
    """The path of a Chromium binary, or None."""
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)


def require_vulkan() -> None:
    require(vulkan_on_cpu(), "mesa-vulkan-drivers libvulkan1")


def require_chromium() -> str:
    """The path of Chromium; skips (fails under CI) the calling test when there is none."""
    path = chromium()
    require(None if path else "no Chromium browser", "chromium fonts-dejavu-core")
    assert path is not None
    return path
