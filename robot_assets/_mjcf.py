"""What every robot built with dm_control's mjcf shares: 1/120 s implicit-fast physics, contact defaults,
unit-range motors, a light and a checkered floor."""

from __future__ import annotations

from dm_control import mjcf


def new_model(
    name: str, *, armature: float, damping: float, density: float, max_torque: float
) -> mjcf.RootElement:
    """An empty MJCF model with the shared defaults; robots add their bodies, actuators and keyframes."""
    root = mjcf.RootElement(model=name)
    root.compiler.angle = "radian"
    root.compiler.autolimits = True
    root.option.timestep = 1.0 / 120.0
    root.option.integrator = "implicitfast"
    root.default.joint.armature = armature
    root.default.joint.damping = damping
    root.default.geom.contype = 1
    root.default.geom.conaffinity = 0
    root.default.geom.condim = 3
    root.default.geom.density = density
    root.default.geom.friction = (1.0, 0.5, 0.5)
    root.default.motor.ctrlrange = (-1.0, 1.0)
    root.default.motor.gear = (max_torque,)
    root.asset.add(
        "texture", name="grid", type="2d", builtin="checker", rgb1=(0.1, 0.2, 0.3), rgb2=(0.2, 0.3, 0.4),
        width=300, height=300,
    )  # fmt: skip
    grid = root.asset.add("material", name="grid", texture="grid", texrepeat=(40, 40), reflectance=0.2)
    root.worldbody.add("light", name="sun", pos=(0, 0, 5), dir=(0, 0, -1), directional=True)
    root.worldbody.add(
        "geom", name="floor", type="plane", size=(0, 0, 0.05), material=grid, contype=1, conaffinity=1
    )
    return root
