"""The scenario and its plant: the YAML schema and its limits, loading and validation, the gains
and speeds, the plant builder, vendor-model fixes, meshes, obstacles and the task templates."""
