#!/usr/bin/env python3
"""Write the MJCF of a shell-backed quadruped that meets shellflip's robot contract.

The robot is the one of docs/robot.md: a shell whose cross-section is a circular segment (an arc
of radius R closed by a flat belly at distance h from the arc centre), four legs of a hip and a
knee hinge about the long axis, position servos on all eight joints, a gyro at the IMU site and a
touch sensor on each foot, keyframes ``inverted`` and ``standing``. Every size, mass and servo
gain is a parameter; the shell's inertia is that of a thin closed shell of uniform areal density
(arc, belly plate, end caps), integrated numerically here.

``mjcf/small.xml`` is this script's output for the parameters of ``SMALL`` (the test
``scripts/tests/test_make_robot.py`` regenerates it byte for byte):

    scripts/make_robot.py --preset small --out mjcf/small.xml

Then ``shellflip inspect mjcf/small.xml`` checks it against the contract and measures it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class Params:
    """The numbers that make a robot (SI units)."""

    name: str
    #: Shell length along x, arc radius R and belly-chord distance h from the arc centre (m).
    length: float
    arc_radius: float
    chord_height: float
    #: Mass of the shell alone (kg).
    shell_mass: float
    #: Hips at x = ±hip_x, inset from the chord end by hip_inset along it and hip_drop below it (m).
    hip_x: float
    hip_inset: float
    hip_drop: float
    #: Thigh and shank length (m), capsule radii (m) and masses (kg).
    thigh: float
    shank: float
    thigh_radius: float
    shank_radius: float
    thigh_mass: float
    shank_mass: float
    #: Rubber foot sphere radius (m); its density is 1300 kg/m³.
    foot_radius: float
    #: Hip servo: largest |target| (rad), torque cap (N·m), stiffness (N·m/rad), damping of
    #: the servo (N·m·s/rad) and of the joint (its speed limit), armature (kg·m²).
    hip_target: float
    hip_torque: float
    hip_kp: float
    hip_kv: float
    hip_damping: float
    knee_torque: float
    knee_kp: float
    knee_kv: float
    knee_damping: float
    armature: float


#: The second robot in the repository: 2 kg, 0.5 m long, a flatter shell (edge 74.5°).
SMALL = Params(
    name="small",
    length=0.5,
    arc_radius=0.30,
    chord_height=0.08,
    shell_mass=1.55,
    hip_x=0.2,
    hip_inset=0.02,
    hip_drop=0.02,
    thigh=0.12,
    shank=0.12,
    thigh_radius=0.012,
    shank_radius=0.010,
    thigh_mass=0.07,
    shank_mass=0.035,
    foot_radius=0.011,
    hip_target=1.45,
    hip_torque=3.8,
    hip_kp=12.7,
    hip_kv=0.13,
    hip_damping=0.39,
    knee_torque=6.4,
    knee_kp=64.0,
    knee_kv=0.39,
    knee_damping=0.13,
    armature=0.002,
)

PRESETS = {"small": SMALL}

#: Points per arc of the shell mesh (1.3° per facet at 121: see docs/model.md).
ARC_POINTS = 121
FOOT_DENSITY = 1300.0
LEGS = ("fl", "fr", "hl", "hr")


def thin_shell_inertia(p: Params, n: int = 1200) -> tuple[float, tuple[float, float, float]]:
    """Centre of mass height (along z from the arc centre) and principal inertia (kg m²) of the
    thin closed shell of uniform areal density, by the midpoint rule on each of its surfaces."""
    r, h, half = p.arc_radius, p.chord_height, p.length / 2
    edge = math.acos(h / r)
    c = math.sqrt(r * r - h * h)
    mid = (np.arange(n) + 0.5) / n
    x = mid * p.length - half
    points, weights = [], []
    a, xa = np.meshgrid(mid * 2 * edge - edge, x)
    points.append(np.stack([xa.ravel(), r * np.sin(a).ravel(), r * np.cos(a).ravel()], 1))
    weights.append(np.full(a.size, r * (2 * edge / n) * (p.length / n)))
    y, xb = np.meshgrid(mid * 2 * c - c, x)
    points.append(np.stack([xb.ravel(), y.ravel(), np.full(y.size, h)], 1))
    weights.append(np.full(y.size, (2 * c / n) * (p.length / n)))
    yc, zc = np.meshgrid(mid * 2 * r - r, h + mid * (r - h))
    inside = yc**2 + zc**2 <= r * r
    for end in (-half, half):
        k = int(inside.sum())
        points.append(np.stack([np.full(k, end), yc[inside], zc[inside]], 1))
        weights.append(np.full(k, (2 * r / n) * ((r - h) / n)))
    pts = np.concatenate(points)
    w = np.concatenate(weights)
    w *= p.shell_mass / w.sum()
    com = (pts * w[:, None]).sum(0) / p.shell_mass
    q = pts - com
    inertia = (
        float((w * (q[:, 1] ** 2 + q[:, 2] ** 2)).sum()),
        float((w * (q[:, 0] ** 2 + q[:, 2] ** 2)).sum()),
        float((w * (q[:, 0] ** 2 + q[:, 1] ** 2)).sum()),
    )
    return float(com[2]), inertia


def mesh_vertices(p: Params) -> str:
    """Two arcs of ``ARC_POINTS`` points at x = ±length/2 (their convex hull is the shell)."""
    edge = math.acos(p.chord_height / p.arc_radius)
    out = []
    for x in (-p.length / 2, p.length / 2):
        for i in range(ARC_POINTS):
            a = -edge + 2 * edge * i / (ARC_POINTS - 1)
            y, z = p.arc_radius * math.sin(a), p.arc_radius * math.cos(a)
            out.append(f"{x:.4f} {y + 0.0:.5f} {z:.5f}")
    return "  ".join(out)


def leg(p: Params, name: str, x: float, y: float, z: float) -> str:
    """One leg's bodies, joints, geoms and foot site."""
    return f"""      <body name="thigh_{name}" pos="{x:g} {y:g} {z:g}">
        <joint name="hip_{name}" class="hip"/>
        <geom name="thigh_{name}" class="limb" fromto="0 0 0 0 0 -{p.thigh:g}" mass="{p.thigh_mass:g}"/>
        <body name="shin_{name}" pos="0 0 -{p.thigh:g}">
          <joint name="knee_{name}" class="knee"/>
          <geom name="shin_{name}" class="limb" fromto="0 0 0 0 0 -{p.shank:g}"
                size="{p.shank_radius:g}" mass="{p.shank_mass:g}"/>
          <geom name="foot_{name}" class="foot" pos="0 0 -{p.shank:g}"/>
          <site name="foot_{name}" pos="0 0 -{p.shank:g}" size="{1.25 * p.foot_radius:.4f}"/>
        </body>
      </body>
"""


def mjcf(p: Params) -> str:
    """The whole MJCF text of the robot ``p``."""
    r, h = p.arc_radius, p.chord_height
    edge = math.degrees(math.acos(h / r))
    chord = 2 * math.sqrt(r * r - h * h)
    com_z, (ixx, iyy, izz) = thin_shell_inertia(p)
    hip_y = chord / 2 - p.hip_inset
    hip_z = h - p.hip_drop
    foot_mass = FOOT_DENSITY * 4 / 3 * math.pi * p.foot_radius**3
    total = p.shell_mass + 4 * (p.thigh_mass + p.shank_mass + foot_mass)
    stand_z = p.thigh + p.shank + p.foot_radius - hip_z
    legs = "".join(
        leg(p, name, sx * p.hip_x, sy * hip_y, hip_z)
        for name, (sx, sy) in zip(LEGS, [(1, 1), (1, -1), (-1, 1), (-1, -1)])
    )
    actuators = "".join(
        f'    <general name="{j}_{n}" class="{j}_servo" joint="{j}_{n}"/>\n' for j in ("hip", "knee") for n in LEGS
    )
    joint_sensors = "".join(
        f'    <jointpos name="{j}_{n}_pos" joint="{j}_{n}"/>\n    <jointvel name="{j}_{n}_vel" joint="{j}_{n}"/>\n'
        for n in LEGS
        for j in ("hip", "knee")
    )
    touch = "".join(f'    <touch name="foot_{n}_touch" site="foot_{n}"/>\n' for n in LEGS)
    zeros = " ".join(["0"] * 8)
    return f"""<!--
  shellflip robot "{p.name}", written by scripts/make_robot.py (do not edit by hand: change the
  script's parameters and regenerate). {total:.2f} kg, {p.length:g} m long; shell arc radius
  R = {r:g} m closed by the belly chord at h = {h:g} m from the arc centre (chord {chord:.3f} m,
  edge angle acos(h/R) = {edge:.1f} deg); legs {p.thigh:g} + {p.shank:g} m; hip torque cap
  {p.hip_torque:g} N m. Frames as in mjcf/robot.xml (docs/model.md); the contract: docs/robot.md.
-->
<mujoco model="shellflip-{p.name}">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="0.002"/>

  <asset>
    <mesh name="shell" vertex="{mesh_vertices(p)}"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    <default class="limb">
      <geom type="capsule" size="{p.thigh_radius:g}" rgba="0.25 0.25 0.3 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="{p.foot_radius:g}" density="{FOOT_DENSITY:g}"
            friction="1.2 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip">
      <joint type="hinge" axis="1 0 0" range="-1.6 1.6" limited="true"
             damping="{p.hip_damping:g}" armature="{p.armature:g}"/>
    </default>
    <default class="knee">
      <joint type="hinge" axis="1 0 0" range="-0.2 2.6" limited="true"
             damping="{p.knee_damping:g}" armature="{p.armature:g}"/>
    </default>
    <default class="hip_servo">
      <general ctrllimited="true" ctrlrange="-{p.hip_target:g} {p.hip_target:g}"
               forcelimited="true" forcerange="-{p.hip_torque:g} {p.hip_torque:g}"
               gaintype="fixed" biastype="affine" gainprm="{p.hip_kp:g}" biasprm="0 -{p.hip_kp:g} -{p.hip_kv:g}"/>
    </default>
    <default class="knee_servo">
      <general ctrllimited="true" ctrlrange="-0.2 2.6"
               forcelimited="true" forcerange="-{p.knee_torque:g} {p.knee_torque:g}"
               gaintype="fixed" biastype="affine" gainprm="{p.knee_kp:g}" biasprm="0 -{p.knee_kp:g} -{p.knee_kv:g}"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="1" rgba="0.8 0.85 0.8 1"/>
    <body name="shell" pos="0 0 {r:g}" quat="0 1 0 0">
      <freejoint name="root"/>
      <inertial pos="0 0 {com_z:.4f}" mass="{p.shell_mass:g}" diaginertia="{ixx:.5f} {iyy:.5f} {izz:.5f}"/>
      <geom name="shell" type="mesh" mesh="shell" rgba="0.2 0.5 0.85 1"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
{legs}    </body>
  </worldbody>

  <actuator>
{actuators}  </actuator>

  <sensor>
    <framequat name="body_quat" objtype="site" objname="imu"/>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_acc" site="imu"/>
{joint_sensors}{touch}  </sensor>

  <keyframe>
    <key name="inverted" qpos="0 0 {r:g} 0 1 0 0 {zeros}"/>
    <key name="standing" qpos="0 0 {stand_z:.3f} 1 0 0 0 {zeros}"/>
  </keyframe>
</mujoco>
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", choices=sorted(PRESETS), required=True)
    parser.add_argument("--out", type=Path, required=True, help="the MJCF file to write")
    args = parser.parse_args(argv)
    text = mjcf(PRESETS[args.preset])
    tmp = args.out.with_name(args.out.name + ".tmp")
    try:
        tmp.write_text(text)
        tmp.replace(args.out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        print(f"error: cannot write {args.out}: {e.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
