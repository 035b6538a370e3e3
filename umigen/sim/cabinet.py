"""The cabinet of ``CloseDrawer`` as MJCF: a shell with one drawer on a slide joint, and its dimensions.

Cabinet frame: origin at the bottom centre on the table top, the drawer opens along ``-x``; the slide
joint's position is the opening in metres (0 = closed). Pure text, no robosuite import.
"""

from __future__ import annotations

DEPTH, WIDTH, HEIGHT, WALL = 0.20, 0.26, 0.14, 0.01
"""Cabinet outer size (m) along its x, y, z and wall thickness."""
HANDLE_REACH = 0.035
"""How far the handle bar's front stands off the drawer's front panel (m)."""
OPEN_RANGE_M = (0.08, 0.12)
CLOSED_M = 0.01
MAX_OPEN_M = 0.16


def _box(name: str, pos: tuple[float, float, float], half: tuple[float, float, float], material: str) -> str:
    p = " ".join(f"{v:.4f}" for v in pos)
    s = " ".join(f"{v:.4f}" for v in half)
    return f'<geom name="{name}" type="box" pos="{p}" size="{s}" material="{material}" group="0"/>'


def cabinet_xml() -> str:
    """The cabinet's MJCF, in robosuite's object layout (``object`` body plus bottom/top/radius sites)."""
    d, w, h, t = DEPTH / 2, WIDTH / 2, HEIGHT, WALL
    shell = [
        _box("bottom", (0, 0, t / 2), (d, w, t / 2), "shell"),
        _box("top", (0, 0, h - t / 2), (d, w, t / 2), "shell"),
        _box("left", (0, w - t / 2, h / 2), (d, t / 2, h / 2), "shell"),
        _box("right", (0, -(w - t / 2), h / 2), (d, t / 2, h / 2), "shell"),
        _box("back", (d - t / 2, 0, h / 2), (t / 2, w, h / 2), "shell"),
    ]
    gap = 0.003  # clearance between drawer and shell
    inner_w, tray_h = w - t - gap, 0.07
    x0, x1 = -d + t / 2, d - t - gap  # drawer front panel centre .. back of the tray
    tray_mid, tray_half = (x0 + x1) / 2, (x1 - x0) / 2
    z_floor = t + gap
    drawer = [
        _box("front", (x0, 0, h / 2), (t / 2, inner_w, h / 2 - t - gap), "front"),
        _box("floor", (tray_mid, 0, z_floor + t / 2), (tray_half, inner_w, t / 2), "tray"),
        _box(
            "tray_l",
            (tray_mid, inner_w - t / 2, z_floor + tray_h / 2),
            (tray_half, t / 2, tray_h / 2),
            "tray",
        ),
        _box(
            "tray_r",
            (tray_mid, -inner_w + t / 2, z_floor + tray_h / 2),
            (tray_half, t / 2, tray_h / 2),
            "tray",
        ),
        _box("tray_b", (x1 - t / 2, 0, z_floor + tray_h / 2), (t / 2, inner_w, tray_h / 2), "tray"),
        _box("handle", (-d - HANDLE_REACH + 0.008, 0, h / 2), (0.008, 0.07, 0.008), "handle"),
        _box("post_l", (-d - HANDLE_REACH / 2, 0.055, h / 2), (HANDLE_REACH / 2, 0.006, 0.006), "handle"),
        _box("post_r", (-d - HANDLE_REACH / 2, -0.055, h / 2), (HANDLE_REACH / 2, 0.006, 0.006), "handle"),
    ]
    return f"""<mujoco model="cabinet">
  <asset>
    <material name="shell" rgba="0.55 0.38 0.22 1" specular="0.2"/>
    <material name="front" rgba="0.85 0.75 0.55 1" specular="0.2"/>
    <material name="tray" rgba="0.70 0.60 0.45 1" specular="0.2"/>
    <material name="handle" rgba="0.25 0.25 0.28 1" specular="0.5"/>
  </asset>
  <worldbody>
    <body>
      <body name="object">
        {"".join(shell)}
        <body name="drawer">
          <inertial pos="{tray_mid:.4f} 0 {h / 2:.4f}" mass="0.6" diaginertia="0.004 0.004 0.004"/>
          <joint name="slide" type="slide" axis="-1 0 0" range="0 {MAX_OPEN_M}" limited="true"
                 damping="4" frictionloss="0.3" armature="0.05"/>
          {"".join(drawer)}
        </body>
      </body>
      <site name="bottom_site" pos="0 0 0" rgba="0 0 0 0" size="0.005"/>
      <site name="top_site" pos="0 0 {h}" rgba="0 0 0 0" size="0.005"/>
      <site name="horizontal_radius_site" pos="{d} {w} 0" rgba="0 0 0 0" size="0.005"/>
    </body>
  </worldbody>
</mujoco>
"""
