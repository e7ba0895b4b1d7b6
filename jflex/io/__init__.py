"""The process's inputs and outputs: atomic writes and strict JSON (`_atomic`), input files read
safely (`_input_files`), checksummed checkpoint folders (`_checkpoint_files`), the progress bar
(`_progress`), signals as `Interrupted` (`_signals`) and a run's cost estimate (`_budget`).
Nothing here imports the rest of jflex."""
