"""The world process: sim clock, scenario, explorer detection and photographer camera sensors,
collision and separation monitoring, and the mission recorder."""
