# The `train` program arrives with the trainer issue.
