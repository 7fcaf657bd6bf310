"""What a run leaves: metrics, result files, figures and animations."""
