"""Layer 2, motion: Cartesian trajectories (eq. 26), the paper's cases, closed-loop inverse
kinematics (eq. 11-19) and computed-torque control (eq. 24-25)."""
