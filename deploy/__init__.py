"""Launcher and CLI: starts whole missions or single roles."""
