"""The grasp-selection paper's experiments: its scenario and diagram, reach datasets and CSV,
HMM training (fit, scoring, cross-validation, grid, selection), evaluation, grasp evaluation,
metrics and bench cases."""
