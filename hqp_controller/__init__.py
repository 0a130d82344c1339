"""Stack of tasks solved by hierarchical quadratic programming (thesis ch. 2-4)."""
