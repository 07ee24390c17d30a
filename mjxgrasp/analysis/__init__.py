"""Analyses to run on one's own evaluations and exports (eval.py's output folders).

Each module is a library of functions and a command, `python -m mjxgrasp.analysis.NAME`:
`tables` writes a study's tables into its report, `seed_subsets` says what groups of fewer
seeds would have shown, `versus_scripted` compares trained models with the zero action case by
case, `episode_ends` says where the trials that are not held end, and `action_ablation` says
which parts of a policy's action help.
"""
