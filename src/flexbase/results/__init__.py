"""What a run leaves: result files, figures and animations."""
