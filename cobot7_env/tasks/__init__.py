"""Layer 5, tasks of the Gymnasium environments: each owns its reference or goal, reward and success test."""
