"""The separation the swarm keeps between drones, shared by the planners, the GCS and the reports.

`R_SEP_M` is the distance (centre to centre) that flight plans keep from each other: with the
vehicle radius of 0.3 m it leaves 3.4 m of air, room for tracking error and a gust. 1 m is drawn
beside it in the separation plot as the line below which two rotors all but touch.
"""

R_SEP_M = 4.0  # [m] planned separation between two drones' centres
NEAR_MISS_M = 1.0  # [m] centre to centre: a near miss
