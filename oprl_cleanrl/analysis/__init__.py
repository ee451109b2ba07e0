"""The results tool (oprl_cleanrl/results.py) as modules, one per concern: runs (reading run folders), table1,
figures (shared figure style, learning curves), onoff (pivot costs), ablation, aggregates (rliable), report
(writes an output folder)."""
