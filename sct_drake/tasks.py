"""The object database (paper sec. III: "Hierarchies of object classes are stored in the Object
Database") and, in time, the task templates of sec. VI.

Object classes form a small tree; a class inherits the task template of its nearest ancestor
that has one. Classes with no template in their ancestry (furniture) are obstacles only.
"""

from __future__ import annotations

# class -> parent class (None for the root)
OBJECT_CLASSES: dict[str, str | None] = {
    "object": None,
    "furniture": "object",
    "table": "furniture",
    "shelf": "furniture",
    "cylindrical_container": "object",
    "mug": "cylindrical_container",
    "container": "cylindrical_container",
    "drawer_handle": "object",
    "drawer_horizontal": "drawer_handle",
    "drawer_vertical": "drawer_handle",
}


def class_ancestry(object_class: str) -> list[str]:
    """``[object_class, parent, ..., "object"]``; raises ValueError for an unknown class."""
    if object_class not in OBJECT_CLASSES:
        raise ValueError(f"unknown object class '{object_class}'")
    chain = []
    current: str | None = object_class
    while current is not None:
        chain.append(current)
        current = OBJECT_CLASSES[current]
    return chain
