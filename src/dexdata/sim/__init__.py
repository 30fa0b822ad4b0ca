"""SAPIEN physics helpers shared by every stage that simulates (physics only, no renderer)."""
