"""IROS-Nav evaluation: demo and lockstep evaluation harness."""
