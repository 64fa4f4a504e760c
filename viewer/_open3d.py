"""Import Open3D, or say exactly what the machine lacks (one line, exit 2)."""
from __future__ import annotations

import ctypes.util
import glob
import os

from toolkit.errors import MissingDependency, MotionlapError

VULKAN_ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")


def check_vulkan() -> None:
    """Open3D renders through Vulkan; without a GPU Mesa's lavapipe does it."""
    if ctypes.util.find_library("vulkan") is None:
        raise MotionlapError("no Vulkan loader (libvulkan.so.1): apt-get install libvulkan1 "
                             "mesa-vulkan-drivers")
    icds = [f for d in VULKAN_ICD_DIRS for f in glob.glob(os.path.join(d, "*.json"))]
    if os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES"):
        return
    if not icds:
        raise MotionlapError("no Vulkan driver found (no ICD file in /usr/share/vulkan/icd.d): "
                             "apt-get install mesa-vulkan-drivers (software rendering, lavapipe)")


def check_display() -> None:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise MotionlapError("no display (DISPLAY is not set): run it on a desktop, or on a "
                             "virtual screen: apt-get install xvfb, then xvfb-run -a motionlap "
                             "view ...; `motionlap render` needs no display")


def import_open3d(window: bool = False):
    """``open3d``, after checking the display (for windows) and the Vulkan driver."""
    if window:
        check_display()
    check_vulkan()
    try:
        import open3d
    except ImportError as e:
        if "libusb" in str(e):
            raise MotionlapError("Open3D needs libusb: apt-get install libusb-1.0-0") from None
        raise MissingDependency("open3d", "viewer", "the viewer") from None
    except OSError as e:  # a shared library the wheel links to is missing
        lib = "libusb-1.0-0" if "libusb" in str(e) else "the library it names"
        raise MotionlapError(f"Open3D cannot load ({e}): apt-get install {lib}") from None
    return open3d
