"""Scenario schemas, diagram builders, experiments, metrics and the CLI."""
