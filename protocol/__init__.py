"""FlockSight's contract: message types, keys, bus set-up, shared world types and pure geometry.

Imports none of the other FlockSight packages; every other package may import it.
"""
