"""Input and output: scenario files, result files, figures."""
