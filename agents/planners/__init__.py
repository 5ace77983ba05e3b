"""Photographer and explorer planning: viewpoints, grid A* paths, coverage patterns (pure)."""
