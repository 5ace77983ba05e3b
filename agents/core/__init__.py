"""The drones' behaviour as pure cores: fed events, returning actions, never blocking.

A core (`PhotographerCore`, `ExplorerCore`) owns its drone's phase, orders, plan and giving-way;
the role's driver (agents/photographer.py, agents/explorer.py, over agents/driver.py) drains the
link, the camera and the planning process into it, calls `tick(now, pose)`, and carries out the
actions it returns. Nothing here touches a socket, a thread or the clock: tests drive the cores
with hand-made events and a hand-moved clock.
"""
