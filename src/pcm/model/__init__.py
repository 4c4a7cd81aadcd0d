"""The model wing: designs (legs, rods, joints, the built-in designs), rods, rotations
(so3), poses and limits. No solving here (docs/architecture.md)."""
