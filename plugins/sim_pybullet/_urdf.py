"""URDF text of the vehicle, generated from :class:`landing.VehicleParams`.

pybullet_data ships no quadrotor, and a generated file keeps the PyBullet vehicle the same
Hummingbird as in the other backends: one rigid base link whose inertial frame is the body
origin (so PyBullet's base pose, which is the inertial frame's, is the body pose), the RotorS
collision box, and rotor discs for the GUI only.
"""

from __future__ import annotations

from landing import VehicleParams

__all__ = ["vehicle_urdf"]

# RotorS models the rotor as a 5 mm thick cylinder (METHOD.md section 9); visual only here.
_ROTOR_DISC_LENGTH_M = 0.005


def _xyz(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def vehicle_urdf(vehicle: VehicleParams) -> str:
    """A one-link URDF: mass, diagonal inertia and collision box at the origin, visual rotor discs.

    Load it with ``URDF_USE_INERTIA_FROM_FILE``: without that flag PyBullet replaces the inertia
    by the collision box's, which would make the vehicle rotate 1.7 to 5 times too easily.
    """
    ixx, iyy, izz = (float(v) for v in vehicle.inertia_kg_m2)
    rotors = []
    for i, hub in enumerate(vehicle.rotor_positions_body_m):
        rotors.append(
            f'    <visual name="rotor_{i}">\n'
            f'      <origin xyz="{_xyz(hub)}" rpy="0 0 0"/>\n'
            f'      <geometry><cylinder radius="{float(vehicle.rotor_radius_m):.9g}" '
            f'length="{_ROTOR_DISC_LENGTH_M}"/></geometry>\n'
            f'      <material name="rotor"><color rgba="0.2 0.2 0.2 0.6"/></material>\n'
            f'    </visual>\n')
    box = _xyz(vehicle.collision_box_m)
    return (
        '<?xml version="1.0"?>\n'
        '<robot name="hummingbird">\n'
        '  <link name="base_link">\n'
        '    <inertial>\n'
        '      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <mass value="{float(vehicle.mass_kg):.9g}"/>\n'
        f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/>\n'
        '    </inertial>\n'
        '    <collision>\n'
        '      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <geometry><box size="{box}"/></geometry>\n'
        '    </collision>\n'
        '    <visual name="body">\n'
        '      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <geometry><box size="{box}"/></geometry>\n'
        '      <material name="body"><color rgba="0.1 0.3 0.8 1"/></material>\n'
        '    </visual>\n'
        + "".join(rotors)
        + '  </link>\n'
        '</robot>\n')
