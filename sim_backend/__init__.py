"""The kinematic grid world: ground truth, safety monitor and plan validator."""
