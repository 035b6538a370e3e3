"""Which RealSense devices are connected, and which of them the installed librealsense can drive.

The L515 (lidar depth) and T265 (tracking) were dropped after librealsense 2.53.1: later SDKs, and
every pyrealsense2 wheel on PyPI that installs here (2.54 and up), do not enumerate them at all. So
besides the devices the SDK reports, the USB bus is scanned (``/sys/bus/usb/devices``) for known
RealSense product ids, and a device the SDK cannot drive is named with the reason. docs/record.md says
how to build librealsense 2.53.1 with its Python wrapper.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
from pathlib import Path

import pyrealsense2 as rs

LAST_SDK_WITH_L500_T265 = (2, 53)
LEGACY_LINES = {"L500": "L515", "T200": "T265"}
# (vendor, product) -> (name, product line); the T265 re-enumerates after its firmware boots.
USB_IDS: dict[tuple[str, str], tuple[str, str]] = {
    ("8086", "0b64"): ("Intel RealSense L515", "L500"),
    ("8086", "0b3d"): ("Intel RealSense L515 (pre-production)", "L500"),
    ("8087", "0b37"): ("Intel RealSense T265", "T200"),
    ("03e7", "2150"): ("Intel RealSense T265 (boot loader)", "T200"),
    ("8086", "0b07"): ("Intel RealSense D435", "D400"),
    ("8086", "0b3a"): ("Intel RealSense D435I", "D400"),
    ("8086", "0ad3"): ("Intel RealSense D415", "D400"),
    ("8086", "0b5c"): ("Intel RealSense D455", "D400"),
}
USB_ROOT = Path("/sys/bus/usb/devices")


@dataclasses.dataclass(frozen=True)
class DeviceInfo:
    """A device seen: its name, serial (empty when only seen on USB), product line, and whether the
    installed SDK drives it (``reason`` when not)."""

    name: str
    serial: str
    product_line: str
    drivable: bool
    reason: str = ""


def sdk_version() -> tuple[int, ...]:
    """The installed pyrealsense2's version, e.g. ``(2, 59, 1)``."""
    return tuple(int(p) for p in importlib.metadata.version("pyrealsense2").split(".")[:3])


def sdk_drives(product_line: str, version: tuple[int, ...] | None = None) -> bool:
    """Whether librealsense ``version`` (default: installed) supports a product line (L500, T200, D400…)."""
    version = version or sdk_version()
    return product_line not in LEGACY_LINES or tuple(version[:2]) <= LAST_SDK_WITH_L500_T265


def _info(device: rs.device, field: rs.camera_info) -> str:
    return device.get_info(field) if device.supports(field) else ""


def usb_devices(root: Path = USB_ROOT) -> list[tuple[str, str]]:
    """(name, product line) of every known RealSense product id on the USB bus."""
    found = []
    for entry in sorted(root.glob("*")) if root.is_dir() else []:
        try:
            ids = ((entry / "idVendor").read_text().strip(), (entry / "idProduct").read_text().strip())
        except OSError:
            continue
        if ids in USB_IDS:
            found.append(USB_IDS[ids])
    return found


def connected_devices(context: rs.context | None = None, usb_root: Path = USB_ROOT) -> list[DeviceInfo]:
    """The devices the SDK enumerates, then the RealSense devices on USB that it does not."""
    context = context or rs.context()
    version = ".".join(map(str, sdk_version()))
    out = []
    lines_seen = []
    for device in context.query_devices():
        line = _info(device, rs.camera_info.product_line)
        lines_seen.append(line)
        out.append(
            DeviceInfo(
                _info(device, rs.camera_info.name), _info(device, rs.camera_info.serial_number), line, True
            )
        )
    for name, line in usb_devices(usb_root):
        if line in lines_seen:
            lines_seen.remove(line)
            continue
        reason = (
            f"librealsense {version} dropped the {LEGACY_LINES[line]}: "
            "install librealsense 2.53.1 (docs/record.md)"
            if not sdk_drives(line)
            else f"on USB but librealsense {version} does not enumerate it (permissions? udev rules?)"
        )
        out.append(DeviceInfo(name, "", line, False, reason))
    return out
