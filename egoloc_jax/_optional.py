"""Imports of optional reference libraries, with their environment quirks handled in one place."""

from __future__ import annotations

import ctypes
from types import ModuleType

__all__ = ["import_open3d"]


def import_open3d() -> ModuleType:
    """Import Open3D (a test and benchmark reference, never a core dependency).

    Open3D links against libusb-1.0, which a bare machine lacks. The `libusb-package` wheel ships
    that library; loading it first, globally, lets the dynamic linker resolve Open3D's dependency by
    its soname without a system package.
    """
    try:
        import libusb_package

        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
    except (ImportError, OSError, TypeError):
        pass  # a system libusb may still be there; Open3D's own import error says if not
    import open3d

    return open3d
