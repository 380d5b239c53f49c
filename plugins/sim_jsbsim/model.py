"""The JSBSim model files generated from :class:`landing.VehicleParams`: an aircraft and a planet.

The aircraft is a rigid body with no engines: the core computes the rotor forces, and the
simulator writes them each step into four body-frame external forces at the rotor hubs plus
one pure moment. Its only aerodynamics is an isotropic linear drag on the air-relative
velocity, whose coefficient property is zero unless wind is enabled, so that without wind
the dynamics are the other backends' rigid body exactly.

The planet replaces JSBSim's rotating WGS84 Earth by a non-rotating sphere whose GM gives
exactly ``gravity_m_s2`` at the origin, because the other backends integrate a flat world
with constant gravity (9.8 m/s^2, METHOD.md 7.6): the default Earth would give ~9.81 m/s^2 at
mid latitudes (0.1 % more hover thrust) plus centrifugal and Coriolis terms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from landing import VehicleParams

from .frames import (
    FT_M,
    STANDARD_G_FT_S2,
    flu_to_structural_in,
    kg_m2_to_slug_ft2,
    kg_to_slug,
    m_to_ft,
)

__all__ = [
    "MODEL_NAME", "N_ROTORS", "ROTOR_FORCE_PROPS", "ROTOR_MAGNITUDE_PROPS", "TORQUE_PROPS",
    "TORQUE_MAGNITUDE_PROP", "DRAG_COEFFICIENT_PROP", "CONTACT_STIFFNESS_HZ", "aircraft_xml",
    "planet_xml", "write_model",
]

MODEL_NAME = "landing_quad"
N_ROTORS = 4
# Property names the simulator writes every step. Writing a misspelt name would silently
# create a new, unused property, so the simulator checks each against the catalog first.
ROTOR_FORCE_PROPS = tuple(tuple(f"external_reactions/rotor{i}/{c}" for c in "xyz")
                          for i in range(N_ROTORS))
ROTOR_MAGNITUDE_PROPS = tuple(f"external_reactions/rotor{i}/magnitude" for i in range(N_ROTORS))
TORQUE_PROPS = tuple(f"external_reactions/pure_torque/{c}" for c in "lmn")
TORQUE_MAGNITUDE_PROP = "external_reactions/pure_torque/magnitude-lbsft"
DRAG_COEFFICIENT_PROP = "aero/linear-drag-lbs_per_fps"
# Ground contact springs: vertical natural frequency and damping ratio of the vehicle
# resting on its four contacts. 10 Hz keeps omega * dt = 0.13 at the 500 Hz physics step
# (0.63 at the largest accepted step, 10 ms; explicit springs go unstable near 2) and sinks
# ~2.5 mm under the weight.
CONTACT_STIFFNESS_HZ = 10.0
CONTACT_DAMPING_RATIO = 0.7


def _location(v, name: str = "") -> str:
    x, y, z = (float(c) for c in v)
    named = f' name="{name}"' if name else ""
    return f'<location{named} unit="IN"><x>{x!r}</x><y>{y!r}</y><z>{z!r}</z></location>'


def _direction(v) -> str:
    x, y, z = (float(c) for c in v)
    return f"<direction><x>{x!r}</x><y>{y!r}</y><z>{z!r}</z></direction>"


def _contacts(vehicle: VehicleParams) -> str:
    # Four BOGEY contacts at the bottom corners of the collision box, so that a vehicle
    # reaching the (earth-fixed) ground rests on it instead of sinking through the terrain.
    mass_slug = float(kg_to_slug(vehicle.mass_kg))
    omega = 2 * np.pi * CONTACT_STIFFNESS_HZ
    k_lbs_ft = mass_slug * omega**2 / N_ROTORS
    c_lbs_fps = 2 * CONTACT_DAMPING_RATIO * mass_slug * omega / N_ROTORS
    hx, hy = vehicle.collision_box_m[0] / 2, vehicle.collision_box_m[1] / 2
    out = []
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1))):
        loc = flu_to_structural_in(np.array([sx * hx, sy * hy, -vehicle.collision_bottom_m]))
        out.append(f"""
    <contact type="BOGEY" name="foot{i}">
      {_location(loc)}
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.5</rolling_friction>
      <spring_coeff unit="LBS/FT">{k_lbs_ft!r}</spring_coeff>
      <damping_coeff unit="LBS/FT/SEC">{c_lbs_fps!r}</damping_coeff>
      <max_steer unit="DEG">0</max_steer><brake_group>NONE</brake_group><retractable>0</retractable>
    </contact>""")
    return "".join(out)


def aircraft_xml(vehicle: VehicleParams) -> str:
    """The aircraft definition: mass properties, rotor forces, pure torque, linear drag, feet."""
    ixx, iyy, izz = (float(v) for v in kg_m2_to_slug_ft2(vehicle.inertia_kg_m2))
    # JSBSim turns weight back into mass with its own standard-g constant: use the same one.
    weight_lbs = float(kg_to_slug(vehicle.mass_kg)) * STANDARD_G_FT_S2
    span_ft = float(m_to_ft(2 * vehicle.footprint_radius_m))  # turbulence scales by the span
    rotors = []
    for i, pos in enumerate(flu_to_structural_in(vehicle.rotor_positions_body_m)):
        # Direction and magnitude are both properties; the simulator sets magnitude 1 and
        # writes the force components (lbf, FRD) into the direction vector each step.
        rotors.append(f"""
    <force name="rotor{i}" frame="BODY">
      {_location(pos)}
      {_direction((0.0, 0.0, -1.0))}
    </force>""")
    drag_axes = "".join(
        f"""
    <axis name="{axis}"><function name="aero/force/{axis.lower()}-drag-lbs"><product>
      <value>-1</value><property>{DRAG_COEFFICIENT_PROP}</property>
      <property>velocities/{comp}-aero-fps</property></product></function></axis>"""
        for axis, comp in (("X", "u"), ("Y", "v"), ("Z", "w")))
    zero = (0.0, 0.0, 0.0)
    return f"""<?xml version="1.0"?>
<!-- Generated by landing.plugins.sim_jsbsim from VehicleParams; do not edit. -->
<fdm_config name="{MODEL_NAME}" version="2.0" release="ALPHA">
  <fileheader><author>landing</author><description>quadrotor rigid body</description></fileheader>
  <metrics>
    <wingarea unit="FT2">{span_ft**2!r}</wingarea><wingspan unit="FT">{span_ft!r}</wingspan>
    <chord unit="FT">{span_ft!r}</chord>
    <htailarea unit="FT2">0</htailarea><htailarm unit="FT">0</htailarm>
    <vtailarea unit="FT2">0</vtailarea><vtailarm unit="FT">0</vtailarm>
    {_location(zero, "AERORP")}
    {_location(zero, "EYEPOINT")}
    {_location(zero, "VRP")}
  </metrics>
  <mass_balance>
    <ixx unit="SLUG*FT2">{ixx!r}</ixx><iyy unit="SLUG*FT2">{iyy!r}</iyy><izz unit="SLUG*FT2">{izz!r}</izz>
    <ixy unit="SLUG*FT2">0</ixy><ixz unit="SLUG*FT2">0</ixz><iyz unit="SLUG*FT2">0</iyz>
    <emptywt unit="LBS">{weight_lbs!r}</emptywt>
    {_location(zero, "CG")}
  </mass_balance>
  <ground_reactions>{_contacts(vehicle)}
  </ground_reactions>
  <propulsion/>
  <external_reactions>{"".join(rotors)}
    <moment name="pure_torque" frame="BODY">
      {_direction((0.0, 0.0, 1.0))}
    </moment>
  </external_reactions>
  <aerodynamics>
    <property value="0">{DRAG_COEFFICIENT_PROP}</property>{drag_axes}
    <axis name="ROLL"/><axis name="PITCH"/><axis name="YAW"/>
  </aerodynamics>
</fdm_config>
"""


def planet_xml(gravity_m_s2: float, radius_m: float, origin_altitude_m: float) -> str:
    """A non-rotating sphere whose gravity at ``origin_altitude_m`` is ``gravity_m_s2``."""
    # Feet, converted here: JSBSim's own M -> FT factor (3.2808399) is rounded, which at the
    # planet's radius would move the ground by 1 cm.
    radius_ft = float(m_to_ft(radius_m))
    gm_ft3_s2 = gravity_m_s2 / FT_M * float(m_to_ft(radius_m + origin_altitude_m))**2
    return f"""<?xml version="1.0"?>
<planet name="landing-sphere">
  <semimajor_axis unit="FT">{radius_ft!r}</semimajor_axis>
  <semiminor_axis unit="FT">{radius_ft!r}</semiminor_axis>
  <rotation_rate unit="RAD/SEC">0</rotation_rate>
  <GM unit="FT3/SEC2">{gm_ft3_s2!r}</GM>
  <J2>0</J2>
</planet>
"""


def write_model(root: Path, vehicle: VehicleParams, gravity_m_s2: float, radius_m: float,
                origin_altitude_m: float) -> Path:
    """Write aircraft/<name>/<name>.xml and planet.xml under ``root``; return the planet path."""
    aircraft_dir = root / "aircraft" / MODEL_NAME
    aircraft_dir.mkdir(parents=True, exist_ok=True)
    (aircraft_dir / f"{MODEL_NAME}.xml").write_text(aircraft_xml(vehicle))
    planet = root / "planet.xml"
    planet.write_text(planet_xml(gravity_m_s2, radius_m, origin_altitude_m))
    return planet
