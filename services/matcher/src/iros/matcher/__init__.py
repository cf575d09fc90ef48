"""IROS-Nav matcher service."""
