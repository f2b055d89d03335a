"""A box URDF for tests that need objects laid out like a URDF-folder set (e.g. the YCB one)."""

from pathlib import Path

BOX_URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <inertial><mass value="0.15"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0"
      izz="1e-4"/></inertial>
    <visual><geometry><box size="{x} {y} {z}"/></geometry></visual>
    <collision><geometry><box size="{x} {y} {z}"/></geometry></collision>
  </link>
</robot>
"""


def write_box_urdf(path: Path, name: str, size: tuple[float, float, float]) -> None:
    """Write a box of ``size`` (x, y, z metres) named ``name`` as a URDF at ``path``."""
    x, y, z = size
    path.write_text(BOX_URDF.format(name=name, x=x, y=y, z=z))
