"""Drone brains: explorer and photographer, their MAVLink client side and planners."""
