"""IROS-Nav perception service."""
