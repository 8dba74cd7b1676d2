"""Scenario schemas, diagram builders and experiments, by paper (prosthesis/, teleop/), what
both use (shared/), and the CLI (commands/)."""
