"""The machinery every oprl_cleanrl script shares, written once: the common command-line fields and their
checks (args), environments (envs), threads, seeds and device (machine), evaluation workers (evaluation),
videos (video), model files (models), the run folder (runfolder, logger), faults and signals (faults), and
the entry point (cli). A script holds its algorithm, its buffer, its test episode and its training loop."""
