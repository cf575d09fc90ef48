"""IROS-Nav camera source and simulator."""
