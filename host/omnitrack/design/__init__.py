"""The design of the controller, in double precision: the robot file, the paper's model and
control law, the Riccati synthesis, the fixed-point constants and the header, the trajectories
and their feasibility. Nothing here knows of messages, logs or the bench."""
