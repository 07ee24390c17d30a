"""A study on a Slurm cluster: one job array whose task i trains part i (a framework x a seed
range, `train.py ... --resume`), requeued after a SIGTERM to resume from its checkpoint, and a
job after it that collects the parts and evaluates them (docs/cluster.md).

`plan` splits the study and writes its record and batch scripts, `slurm` wraps Slurm's client
commands, `cli` is `python -m mjxgrasp.cluster`, `local` runs a one-node cluster here.
"""
