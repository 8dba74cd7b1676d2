"""The teleoperation paper's experiments: its scenario and diagram, training recordings, HMM
fit and cross-validation, evaluation, classifier replay, window selection, assistance and
bench cases."""
