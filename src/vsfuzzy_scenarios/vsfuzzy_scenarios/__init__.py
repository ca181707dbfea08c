"""Scenarios, pure: the YAMLs, loading and validation, and a scenario run in-process."""
