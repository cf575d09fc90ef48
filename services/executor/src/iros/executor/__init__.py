"""IROS-Nav executor service."""
