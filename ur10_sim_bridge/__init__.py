"""MuJoCo stand-in for the UR10 joint-velocity interface."""
