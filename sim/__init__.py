"""The simulated world: router + relay, world (clock, sensors, recorder), autopilots. Agents and the GCS
never import it."""
