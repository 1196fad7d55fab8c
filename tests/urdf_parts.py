"""URDF text for the tests' own small vendor-style models: a link of one box, a joint."""

INERTIA = '<inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'


def link(name, box=(0.04, 0.04, 0.2), *, collision=True, z=0.1):
    """A link of one box ``box`` (x, y, z sizes) centred ``z`` above its frame."""
    geometry = f'<geometry><box size="{box[0]} {box[1]} {box[2]}"/></geometry>'
    visual = f'<visual><origin xyz="0 0 {z}"/>{geometry}</visual>'
    coll = f'<collision><origin xyz="0 0 {z}"/>{geometry}</collision>' if collision else ""
    return f'<link name="{name}">{INERTIA}{visual}{coll}</link>'


def joint(name, parent, child, *, kind="revolute", xyz=(0, 0, 0.2), axis=(0, 1, 0), lower=-2.0, upper=2.0, mimic=None):
    limit = "" if kind == "fixed" else f'<limit lower="{lower}" upper="{upper}" effort="10" velocity="1"/>'
    extra = f'<mimic joint="{mimic}"/>' if mimic else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}{extra}</joint>'
    )
