"""Where an experiment's runs execute: in this process, on local worker processes, or on a Dask cluster.

Owns the executors (:func:`execute`), the workers' tie to the process that made them
(:func:`die_with_parent`) and the Dask cluster's credentials (:func:`dask_security`); the
experiment runner (:mod:`workbench.studies.experiment`), the effects study and the
validation use them.
"""

from __future__ import annotations

import gc
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from workbench.cases.schema import Key, Walker, read_toml
from workbench.errors import InputError, warn

#: at most this many diagnoses in one study (effects study runs, mismatch study tasks): a month of
#: one core at about a minute each; a count of 10^9 used to hang while its runs were listed
MAX_DIAGNOSES = 50_000


def local_workers(workers, local: bool = True) -> int:
    """The worker processes to start for ``--workers``: InputError (exit 2) unless a positive integer;
    where they run on this machine (``local``), at most the CPUs this process may use, with a
    warning on stderr. Why: every worker is a process that loads numpy, numba and the compiled
    kernels; ``--workers 400`` on the 2-core machine started 401 processes holding 7 GB within
    15 s, still growing (``--workers 100000`` would have taken the machine down), and more
    processes than CPUs run no faster."""
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise InputError(f"must be a positive integer, not {workers!r}", key="--workers")
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if local and workers > cpus:
        warn(f"--workers {workers}: this process may use {cpus} CPU(s); running {cpus} worker process(es)")
        return cpus
    return workers


def execute(todo: list[dict], run, finished, workers: int = 1, executor: str = "local",
            scheduler: str | None = None, security=None, pool=None) -> None:
    """Call ``run(task)`` for every task, and ``finished(row)`` in this process as each one ends.

    Serially, on ``workers`` local processes (``pool``, or one made here), or on a Dask
    cluster; ``run`` must be a module-level function (it is pickled to the workers).
    """
    if executor == "dask":
        _run_dask(todo, run, finished, workers, scheduler, security)
    elif workers == 1:
        for t in todo:
            finished(run(t))
    elif pool is not None:
        futures = [pool.submit(run, t) for t in todo]
        try:
            for f in as_completed(futures):
                finished(f.result())
        except BaseException:
            # a failed task (or a kill) ends the run: cancel the tasks not yet started, or leaving the
            # pool's `with` waits for every one of them before the error is seen (a mismatch study whose
            # every task failed ran on silently for hours, writing no row)
            for f in futures:
                f.cancel()
            raise
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),)) as own:
            execute(todo, run, finished, workers, executor, pool=own)


def die_with_parent(parent: int | None = None) -> None:
    """Pool initializer: the worker is killed when the process that made it dies (even by kill -9).

    On Linux the kernel does it (prctl PR_SET_PDEATHSIG); elsewhere a daemon thread
    watches for the parent's pid to change. Without this, ``kill -9`` of a run
    leaves its workers computing for nobody.
    """
    import signal
    import threading
    import time

    parent = parent or os.getppid()
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    else:
        def watch():
            while os.getppid() == parent:
                time.sleep(1.0)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="die-with-parent").start()
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


def check_executor(executor: str, scheduler: str | None, security: str | None) -> None:
    """``--executor`` one of local and dask, and ``--scheduler`` and ``--security`` only with dask. Why:
    without ``--executor dask`` both were ignored and the runs made here, while the user believed they
    went to the cluster named (session 31's probe)."""
    if executor not in ("local", "dask"):
        raise InputError(f"must be 'local' or 'dask', not {executor!r}", key="--executor")
    for option, value in (("--scheduler", scheduler), ("--security", security)):
        if value is not None and executor != "dask":
            raise InputError(f"goes with --executor dask (the runs would be made here, on this machine's "
                             f"workers, and {option} ignored)", key=option)


def dask_security(scheduler: str | None, security: str | None):
    """The TLS credentials of a Dask run: generated for a local cluster, read from ``--security`` for a scheduler.

    A Dask client and scheduler exchange pickles: whoever can reach an unauthenticated
    scheduler can run code in its workers and in this process. So only TLS with
    client certificates: ``tls://`` addresses, credentials in a TOML file (``ca_file``,
    ``cert``, ``key``: paths, relative to the file).
    """
    try:
        from distributed.security import Security
    except ImportError:
        raise InputError("the dask executor needs the optional extra: pip install 'accident-workbench[cluster]'",
                         key="--executor") from None
    if scheduler is None:
        if security is not None:
            raise InputError("--security goes with --scheduler (a local cluster makes its own credentials)",
                             key="--security")
        try:
            return Security.temporary()  # a fresh CA and certificate for this run only, in memory
        except ImportError:
            raise InputError("a local Dask cluster needs the 'cryptography' package for its TLS credentials: "
                             "pip install 'accident-workbench[cluster]'", key="--executor") from None
    if not scheduler.startswith("tls://"):
        raise InputError(f"{scheduler!r}: only tls:// scheduler addresses are accepted (a plain tcp:// scheduler "
                         "lets anyone who reaches it run code in this process)", key="--scheduler")
    if security is None:
        raise InputError("a tls:// scheduler needs --security FILE (TOML: ca_file, cert, key)", key="--security")
    _, data = read_toml(Path(security), "security")
    w = Walker(str(security))
    d = w.table(data, {"ca_file": Key("string", required=True), "cert": Key("string", required=True),
                       "key": Key("string", required=True)}, "")
    if w.problems:
        raise InputError(w.problems)
    files = {}
    for k in ("ca_file", "cert", "key"):
        p = Path(security).parent / d[k]
        if not p.is_file():
            raise InputError(f"{k}: file {d[k]!r} not found", file=str(security), key=k)
        files[k] = str(p)
    return Security(tls_ca_file=files["ca_file"], tls_client_cert=files["cert"], tls_client_key=files["key"],
                    require_encryption=True)


#: how long a local Dask cluster may take to start its first worker process (s); a worker starts in
#: 2-10 s on the 2-core machine (numpy, numba and the kernels' cache loaded)
DASK_START_TIMEOUT = 120.0


def _first_worker(client, workers: int, timeout: float | None = None) -> None:
    """Wait until the local cluster has a worker: a clear error (exit 2) if none starts within ``timeout``."""
    timeout = DASK_START_TIMEOUT if timeout is None else timeout
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise InputError(f"the local Dask cluster started none of its {workers} worker process(es) within "
                         f"{timeout:g} s; run with --executor local", key="--executor") from None


#: how often a run on a remote scheduler checks that it has workers, and says so on stderr while it has none (s)
DASK_NO_WORKER_EVERY = 60.0


def warn_while_no_workers(client, stop, where: str, every: float = DASK_NO_WORKER_EVERY, say=None) -> None:
    """Until ``stop`` (a threading.Event) is set: every ``every`` seconds, a line on stderr (``say``) if
    the scheduler has no worker. Why: a remote scheduler whose workers are gone (or not yet started,
    as an adaptive cluster starts them only once tasks arrive) holds the tasks without a word, and the
    run waited in silence; a deadline would end an adaptive cluster's legitimate wait, so it warns."""
    say = say or warn   # "workbench run: warning: ...", as every warning of the work
    waited = 0.0
    while not stop.wait(every):
        waited += every
        try:
            n = len(client.scheduler_info().get("workers", {}))
        except Exception:  # the client is closing: nothing left to watch
            return
        if n == 0:
            say(f"waiting {waited:.0f} s: the Dask scheduler at {where} has no worker, so no run "
                "can start; start workers for it, or stop this run (Ctrl-C) and use --executor local")
        else:
            waited = 0.0


def _run_dask(todo: list[dict], run, finished, workers: int, scheduler: str | None, security=None) -> None:
    """Run the tasks on a Dask ``distributed`` cluster: at ``scheduler``, or a local one (TLS, loopback only)."""
    try:
        from distributed import Client, LocalCluster, as_completed as dask_completed
    except ImportError:
        raise InputError("the dask executor needs the optional extra: pip install 'accident-workbench[cluster]'",
                         key="--executor")
    security = security if security is not None else dask_security(scheduler, None)
    cluster = None
    # A Client that was never closed (one whose connection failed in its constructor, say) closes
    # itself in __del__, and distributed's LoopRunner takes one lock shared by every client to start
    # or stop: if the garbage collector runs that __del__ while a new client is starting (holding
    # the lock), the thread waits for itself for ever. Seen in CI: a test's refused probe client,
    # collected during the next client's start (py-spy: Client.__init__ -> LoopRunner.start ->
    # Event() -> gc -> Client.__del__ -> LoopRunner.stop). So garbage goes first, and a client that
    # fails to connect is collected at once.
    gc.collect()
    if scheduler:
        try:
            client = Client(scheduler, security=security, timeout="30s")
        except BaseException:
            gc.collect()
            raise
    else:
        import dask

        # TLS with a generated certificate, on loopback. The scheduler always opens an HTTP server
        # (default :8787, its dashboard and JSON routes hand out addresses and state): here on a
        # random loopback port with no routes at all, so it answers nothing but 404.
        with dask.config.set({"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}):
            # no workers in the constructor: it waits for every one it starts, with no deadline (a CI run
            # hung there for over 5 min, one of two worker processes never registering); they are asked
            # for below and the tasks start as soon as one is up
            cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0", worker_dashboard_address=None,
                                   scheduler_kwargs={"dashboard": False}, protocol="tls://", host="127.0.0.1",
                                   security=security)
        client = Client(cluster, security=security)
        cluster.scale(workers)
    stop = None
    try:
        if cluster is not None:
            _first_worker(client, workers)
        else:
            import threading

            stop = threading.Event()
            threading.Thread(target=warn_while_no_workers, args=(client, stop, scheduler), daemon=True,
                             name="dask-no-worker-warning").start()
        futures = client.map(run, todo, pure=False)
        for f in dask_completed(futures):
            finished(f.result())
    finally:
        if stop is not None:
            stop.set()
        client.close()
        if cluster is not None:
            cluster.close()
