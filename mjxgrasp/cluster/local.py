"""A one-node Slurm cluster on this machine, for trying the cluster commands and for the tests.

`LocalCluster(folder).start()` writes a munge key and a `slurm.conf` (one node: this machine's
CPUs, `proctrack/linuxproc`, `task/none`, `select/cons_tres`) into `folder`, starts `munged`,
`slurmctld` and `slurmd` there in the foreground of their own sessions, and waits until the node
takes jobs; `stop()` ends the three by their process ids. Client commands (sbatch, squeue, ...)
find the cluster through `SLURM_CONF` (`env()`). Nothing outside `folder` is written, no system
service is touched, and the ports are free ones picked at start, so the cluster runs beside any
other. It needs Debian's `slurm-wlm` and `munge` packages (scripts/setup.sh --slurm).

Command line (docs/cluster.md, "A one-node cluster")::

    python -m mjxgrasp.cluster local start DIR   # prints the SLURM_CONF line to export
    python -m mjxgrasp.cluster local stop DIR
"""

from __future__ import annotations

import getpass
import os
import shutil
import socket
import subprocess
import time

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scontrol", "scancel")
# a requeued job waits this long (+1 s) before it may start again: Slurm refuses less than 5
# (and then takes its default, 120 s)
CRED_EXPIRE_S = 5


def missing_programs() -> list[str]:
    """The Slurm and munge programs this machine lacks (an empty list where all are there)."""
    return [name for name in (*DAEMONS, *CLIENTS) if _which(name) is None]


def _which(name: str) -> str | None:
    return shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _memory_mb() -> int:
    with open("/proc/meminfo") as handle:
        for line in handle:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) // 1024
    raise RuntimeError("/proc/meminfo has no MemTotal")


class LocalCluster:
    """munged + slurmctld + slurmd for one node, all files under `folder`."""

    def __init__(self, folder: str | os.PathLike, cpus: int | None = None) -> None:
        self.folder = os.path.abspath(os.fspath(folder))
        self.cpus = cpus or os.cpu_count() or 1
        self.conf = os.path.join(self.folder, "slurm.conf")
        self.node = "localnode"

    def path(self, *parts: str) -> str:
        return os.path.join(self.folder, *parts)

    def env(self) -> dict[str, str]:
        """The environment that points Slurm's client commands at this cluster."""
        return {**os.environ, "SLURM_CONF": self.conf}

    def write_config(self) -> str:
        """The munge key and slurm.conf; returns the config's path."""
        for name, mode in (("etc", 0o700), ("run", 0o755), ("log", 0o700), ("state", 0o700)):
            os.makedirs(self.path(name), exist_ok=True)
            os.chmod(self.path(name), mode)
        # munged checks that its socket's folder (and those above) can be searched by all
        os.chmod(self.folder, 0o755)
        os.makedirs(self.path("spool"), exist_ok=True)
        key = self.path("etc", "munge.key")
        if not os.path.isfile(key):
            with open(os.open(key, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as handle:
                handle.write(os.urandom(1024))
        user = getpass.getuser()
        memory = max(_memory_mb() * 9 // 10, 256)
        lines = [
            "# a one-node cluster written by mjxgrasp.cluster.local",
            "ClusterName=mjxgrasp-local",
            f"SlurmctldHost={socket.gethostname().split('.')[0]}(127.0.0.1)",
            f"SlurmctldPort={_free_port()}",
            f"SlurmdPort={_free_port()}",
            f"SlurmUser={user}",
            f"SlurmdUser={user}",
            "AuthType=auth/munge",
            "CredType=cred/munge",
            f"AuthInfo=socket={self.path('run', 'munge.socket')},cred_expire={CRED_EXPIRE_S}",
            f"StateSaveLocation={self.path('state')}",
            f"SlurmdSpoolDir={self.path('spool')}",
            f"SlurmctldPidFile={self.path('run', 'slurmctld.pid')}",
            f"SlurmdPidFile={self.path('run', 'slurmd.pid')}",
            f"SlurmctldLogFile={self.path('log', 'slurmctld.log')}",
            f"SlurmdLogFile={self.path('log', 'slurmd.log')}",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_CPU",
            "MpiDefault=none",
            "MailProg=/bin/true",
            "ReturnToService=2",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/none",
            # schedule within seconds (a requeued task, a job whose dependency is met)
            "SchedulerType=sched/backfill",
            "SchedulerParameters=sched_interval=2,bf_interval=1",
            f"NodeName={self.node} NodeAddr=127.0.0.1 CPUs={self.cpus} RealMemory={memory} "
            "State=UNKNOWN",
            "PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
        ]
        with open(self.conf, "w") as handle:
            handle.write("\n".join(lines) + "\n")
        return self.conf

    def _pid_file(self, daemon: str) -> str:
        return self.path("run", f"{daemon}.launched")

    def pids(self) -> dict[str, int]:
        """daemon -> the id of the process this cluster started for it (those still recorded)."""
        found = {}
        for daemon in DAEMONS:
            try:
                with open(self._pid_file(daemon)) as handle:
                    found[daemon] = int(handle.read())
            except FileNotFoundError:
                continue
        return found

    def _launch(self, daemon: str, args: list[str]) -> subprocess.Popen:
        program = _which(daemon)
        if program is None:
            raise RuntimeError(
                f"{daemon} is not installed: bash scripts/setup.sh --slurm installs slurm-wlm "
                "and munge"
            )
        log = open(self.path("log", f"{daemon}.out"), "ab")
        process = subprocess.Popen(
            [program, *args],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=self.env(),
        )
        log.close()
        with open(self._pid_file(daemon), "w") as handle:
            handle.write(str(process.pid))
        return process

    def start(self, timeout_s: float = 60.0) -> None:
        """Start the three daemons and wait until the node is idle (RuntimeError naming the
        daemon's log otherwise); a cluster already running in `folder` is refused."""
        running = [d for d, pid in self.pids().items() if _alive(pid)]
        if running:
            raise RuntimeError(f"{self.folder} already runs {', '.join(running)}: stop it first")
        self.write_config()
        socket_path = self.path("run", "munge.socket")
        munged = self._launch(
            "munged",
            [
                "--foreground",
                "--force",
                f"--key-file={self.path('etc', 'munge.key')}",
                f"--socket={socket_path}",
                f"--pid-file={self.path('run', 'munged.pid')}",
                f"--log-file={self.path('log', 'munged.log')}",
                f"--seed-file={self.path('etc', 'munged.seed')}",
            ],
        )
        self._wait(lambda: os.path.exists(socket_path), munged, "munged", timeout_s)
        controller = self._launch("slurmctld", ["-D", "-i", "-f", self.conf])
        self._wait(lambda: self._query(["scontrol", "ping"]), controller, "slurmctld", timeout_s)
        node = self._launch("slurmd", ["-D", "-f", self.conf, "-N", self.node])
        self._wait(self._node_ready, node, "slurmd", timeout_s)

    def _query(self, argv: list[str]) -> str:
        """A client command's output, '' where it fails."""
        done = subprocess.run(
            argv, env=self.env(), capture_output=True, text=True, timeout=30, check=False
        )
        return done.stdout if done.returncode == 0 else ""

    def _node_ready(self) -> bool:
        state = self._query(["sinfo", "--noheader", "--format=%t", "--nodes", self.node]).strip()
        return state in ("idle", "mix", "alloc")

    def _wait(self, ready, process: subprocess.Popen, daemon: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not ready():
            if process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                why = "exited" if process.returncode is not None else f"not ready in {timeout_s} s"
                raise RuntimeError(f"{daemon} {why}; see {self.path('log')}/{daemon}*")
            time.sleep(0.2)

    def stop(self, timeout_s: float = 20.0) -> None:
        """Cancel this cluster's jobs (so no task outlives it), then end the daemons it started
        (SIGTERM, then SIGKILL), slurmd first."""
        controller = self.pids().get("slurmctld")
        if controller is not None and _alive(controller) and self._query(["squeue", "-h"]):
            self._query(["scancel", f"--user={getpass.getuser()}"])
            deadline = time.monotonic() + timeout_s
            while self._query(["squeue", "-h"]) and time.monotonic() < deadline:
                time.sleep(0.2)
        for daemon in reversed(DAEMONS):
            pid = self.pids().get(daemon)
            if pid is None:
                continue
            _end(pid, timeout_s)
            os.remove(self._pid_file(daemon))


def _alive(pid: int) -> bool:
    if pid <= 0:  # never a process group or every process
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a child of this process that ended is a zombie until reaped: reap it
        ended, _ = os.waitpid(pid, os.WNOHANG)
        return ended == 0
    except ChildProcessError:
        return _running_state(pid)


def _running_state(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


def _end(pid: int, timeout_s: float) -> None:
    import signal

    for signum in (signal.SIGTERM, signal.SIGKILL):
        if not _alive(pid):
            return
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + timeout_s
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
