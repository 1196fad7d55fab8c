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


def gripper_arm(tmp_path, *, arm_joints=6, gripper="two", finger_collision=True, name="arm", bare_frames=False):
    """A URDF: a chain of ``arm_joints`` revolute joints, then a gripper: ``two`` prismatic fingers
    (``mimic``: the second mimics the first), ``one`` moving jaw beside a fixed one, or ``fixed``.
    ``bare_frames``: a link without shapes welded beyond the right fingertip and a shapeless
    linkage bar following the left finger (the PR2's gripper has both)."""
    links = [link("base_link", (0.1, 0.1, 0.1), z=0.05)]
    joints = []
    parent = "base_link"
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1), (0, 1, 0)]
    for k in range(arm_joints):
        links.append(link(f"link_{k + 1}", (0.05, 0.05, 0.2)))
        joints.append(joint(f"joint_{k + 1}", parent, f"link_{k + 1}", axis=axes[k % len(axes)], xyz=(0, 0, 0.1 if k == 0 else 0.2)))
        parent = f"link_{k + 1}"
    links.append(link("palm", (0.12, 0.06, 0.04), z=0.02))
    joints.append(joint("palm_mount", parent, "palm", kind="fixed"))
    if gripper in ("two", "mimic"):
        for side, sign in (("left", 1), ("right", -1)):
            links.append(link(f"finger_{side}", (0.02, 0.03, 0.08), collision=finger_collision, z=0.04))
            joints.append(
                joint(
                    f"finger_{side}_joint",
                    "palm",
                    f"finger_{side}",
                    kind="prismatic",
                    xyz=(0.05 * sign, 0, 0.04),
                    axis=(-sign, 0, 0),
                    lower=0.0,
                    upper=0.04,
                    mimic="finger_left_joint" if (gripper == "mimic" and side == "right") else None,
                )
            )
        if bare_frames:
            links.append('<link name="finger_right_tip_frame"/><link name="linkage_bar"/>')
            joints.append(joint("tip_frame_weld", "finger_right", "finger_right_tip_frame", kind="fixed", xyz=(0, 0, 0.08)))
            joints.append(
                joint(
                    "linkage_joint",
                    "palm",
                    "linkage_bar",
                    kind="prismatic",
                    xyz=(0.03, 0, 0.02),
                    axis=(-1, 0, 0),
                    lower=0.0,
                    upper=0.04,
                    mimic="finger_left_joint",
                )
            )
    elif gripper == "one":
        links.append(link("jaw_fixed", (0.02, 0.03, 0.08), z=0.04))
        joints.append(joint("jaw_fixed_mount", "palm", "jaw_fixed", kind="fixed", xyz=(-0.05, 0, 0.04)))
        links.append(link("jaw_moving", (0.02, 0.03, 0.08), z=0.04))
        joints.append(joint("jaw_joint", "palm", "jaw_moving", kind="prismatic", xyz=(0.05, 0, 0.04), axis=(-1, 0, 0), lower=0.0, upper=0.08))
    elif gripper == "fixed":
        for side, sign in (("left", 1), ("right", -1)):
            links.append(link(f"finger_{side}", (0.02, 0.03, 0.08), z=0.04))
            joints.append(joint(f"finger_{side}_joint", "palm", f"finger_{side}", kind="fixed", xyz=(0.05 * sign, 0, 0.04)))
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="{name}">' + "".join(links) + "".join(joints) + "</robot>")
    return path
