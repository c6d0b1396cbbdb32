"""What the user reads and writes: the scenario schema and files, reports,
summaries, plots, the LaTeX export, paths and the command line."""
