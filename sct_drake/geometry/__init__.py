"""Pure maths on numpy and Drake's RigidTransform: SO(3), poses, Task Space Regions, the slerp
interpolation, the active constraints, the bounded Newton solver and the LAPACK calls."""
