"""Maths shared by every layer: quaternions (torch and numpy twins), matmul precision."""
