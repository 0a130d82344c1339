"""Dynamic Movement Primitive trajectory generation (thesis ch. 5)."""
