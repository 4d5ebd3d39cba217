"""Plans of a run made before it: the timing of a path under the voltage limit, for a robot
model or an uncertainty box (path_plan)."""
