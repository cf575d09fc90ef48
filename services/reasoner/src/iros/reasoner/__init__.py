"""IROS-Nav reasoner service."""
