"""Hands: description parsing, kinematics, collision spheres and contact candidates."""
