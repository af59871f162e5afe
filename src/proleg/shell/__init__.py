"""The user's shell around the library: command line, plots and video."""
