"""Where independent tasks run: local worker processes (joblib) or a Dask cluster.

Every parallel loop of the experiments (training-grid cells, evaluation reaches,
teleoperation recordings, fits and online runs) goes through one
:class:`Engine`, chosen on the command line by

- ``--jobs N`` (no ``--cluster``): N local worker processes through joblib's
  active backend (loky unless a ``joblib.parallel_config`` says otherwise),
  N = 1 running every task in this process;
- ``--cluster local:N``: a ``dask.distributed.LocalCluster`` of N worker
  processes of one thread each, started for the command and shut down after
  it (its dashboard address is printed when it starts);
- ``--cluster ADDRESS``: the Dask scheduler at ADDRESS (``tcp://host:8786``,
  or the path of a ``scheduler.json`` file written by ``dask scheduler
  --scheduler-file``), its workers started by whoever runs the cluster. Each
  worker needs intentsim installed at the same version as this process.

Dask needs the ``dask`` extra (``pip install "intentsim[dask]"``); without it
``--cluster`` fails with that one line. Results never depend on the engine:
every task is a function of its arguments (seeds included), and
:meth:`Engine.map` returns them in input order.

On a cluster a task whose worker dies (killed, out of memory, lost) is
rescheduled by the Dask scheduler on another worker (up to
``distributed.scheduler.allowed-failures`` deaths per task, 3 by default; a
task whose workers died more often raises :class:`WorkerLost` here, which the
command line reports in one line), and a task that raises is retried
``retries`` times (default 1) before its error is raised here. Progress
(:mod:`tqdm`, with an ETA) counts the items of finished tasks, wherever they
ran. An interrupted map (Ctrl-C, an exception in the
caller) cancels the tasks not yet finished; an engine that started a
LocalCluster closes it, which stops its workers.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

#: ``--cluster`` prefix of a LocalCluster started for the command.
LOCAL_PREFIX = "local:"
#: How to get Dask.
INSTALL_HINT = 'pip install "intentsim[dask]"'
#: Where a LocalCluster's dashboard listens (localhost only).
DEFAULT_DASHBOARD = "127.0.0.1:8787"
#: Retries of a task that raised, on a cluster (worker deaths are not counted here).
DEFAULT_RETRIES = 1
#: How long to try to reach a ``--cluster ADDRESS`` scheduler.
CONNECT_TIMEOUT = "15s"
#: How long a ``local:N`` cluster's worker processes may take to start (s).
WORKER_START_TIMEOUT = 120.0


class WorkerLost(ConnectionError):
    """A task's workers died more often than the scheduler allows (an OSError, so the
    command line reports it in one line: finished checkpointed work is kept)."""


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@dataclasses.dataclass(frozen=True)
class ClusterSpec:
    """A parsed ``--cluster`` value: ``local`` workers, or a scheduler ``address``."""

    local: int | None = None
    address: str | None = None

    @classmethod
    def parse(cls, text: str) -> ClusterSpec:
        """``local:N`` (N >= 1 worker processes) or a scheduler address / scheduler file."""
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"--cluster must be ADDRESS or local:N, got {text!r}")
        text = text.strip()
        if text.startswith(LOCAL_PREFIX) or text == "local":
            count = text[len(LOCAL_PREFIX):]
            if not count.isdigit() or int(count) < 1:
                raise ValueError(f"--cluster {text}: local:N needs a worker count N >= 1")
            return cls(local=int(count))
        return cls(address=text)


def require_dask() -> None:
    """Raise the one-line ValueError of ``--cluster`` without Dask installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--cluster needs Dask (dask.distributed), which is not installed: "
                         f"{INSTALL_HINT}") from None


def _call(fn: Callable, shared: tuple, items: Sequence[tuple]) -> list:
    """One task: ``fn(*shared, *item)`` for each item of a chunk."""
    return [fn(*shared, *item) for item in items]


def _call_indexed(fn: Callable, shared: tuple, index: int, items: Sequence[tuple]):
    return index, _call(fn, shared, items)


def _identity(value):
    return value


def _probe(address: str) -> None:
    """OSError unless a TCP connection to a ``[tcp://]host:port`` address opens."""
    import socket
    import urllib.parse

    if "://" in address and not address.startswith("tcp://"):
        return  # tls://, ucx://, ...: left to Dask
    parsed = urllib.parse.urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parsed.hostname, parsed.port
    except ValueError as e:
        raise OSError(f"bad address: {e}") from None
    if not host or port is None:
        raise OSError("an address is tcp://HOST:PORT or the path of a scheduler.json file")
    with socket.create_connection((host, port), timeout=float(CONNECT_TIMEOUT.rstrip("s"))):
        pass


def _is_client(value) -> bool:
    try:
        from distributed import Client
    except ImportError:
        return False
    return isinstance(value, Client)


class Engine:
    """Runs independent tasks on local processes (joblib) or a Dask cluster (module doc).

    Args:
        jobs: local worker processes when ``cluster`` is None (1: in this process).
        cluster: None, a ``--cluster`` string (``local:N`` or an address), or a
            ``distributed.Client`` to use (not closed by the engine).
        log: where the engine says which cluster it uses (default: stderr).
        retries: on a cluster, how often a task that raised is run again.
        dashboard: the LocalCluster dashboard's address (None: no dashboard).
        progress: whether maps show a progress bar unless told otherwise (a command's
            engine does; a library caller's, by default, does not).

    Use as a context manager (``with Engine(...) as engine:``); the cluster is
    connected or started on entry and released on exit.
    """

    def __init__(self, jobs: int = 1, cluster=None, *, log: Callable[[str], None] = _stderr,
                 retries: int = DEFAULT_RETRIES, dashboard: str | None = DEFAULT_DASHBOARD,
                 progress: bool = False):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.jobs = jobs
        self.progress = bool(progress)
        self.retries = int(retries)
        self.dashboard = dashboard
        self.log = log
        self._client = None
        self._owned: list = []  # what this engine started and must close, innermost first
        self._spec: ClusterSpec | None = None
        if cluster is None:
            pass
        elif isinstance(cluster, str):
            self._spec = ClusterSpec.parse(cluster)
            require_dask()
        elif _is_client(cluster):
            self._client = cluster
        else:
            raise ValueError(f"cluster must be None, ADDRESS, local:N or a Dask Client, "
                             f"got {cluster!r}")

    # ------------------------------------------------------------ lifecycle

    def check(self) -> None:
        """OSError now if a ``--cluster ADDRESS`` scheduler cannot be reached (before any
        long work; :meth:`start` connects)."""
        address = None if self._spec is None else self._spec.address
        if address is not None and not (address.endswith(".json") and Path(address).is_file()):
            try:
                _probe(address)
            except OSError as e:
                raise OSError(f"--cluster {address}: cannot connect to a Dask scheduler "
                              f"({e})") from None

    @property
    def client(self):
        """The ``distributed.Client``, or None for local joblib workers."""
        return self._client

    @property
    def distributed(self) -> bool:
        return self._client is not None or self._spec is not None

    def start(self) -> Engine:
        if self._client is not None or self._spec is None:
            return self
        from distributed import Client, LocalCluster

        spec = self._spec
        if spec.local is not None:
            # silence_logs: the scheduler's INFO chatter is not the user's output
            cluster = LocalCluster(n_workers=spec.local, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=self.dashboard,
                                   silence_logs=logging.WARNING)
            self._owned.append(cluster)
            try:
                client = Client(cluster)
            except BaseException:
                self.close()
                raise
            self._owned.insert(0, client)
            try:  # tasks would wait for ever on workers that never came up
                client.wait_for_workers(spec.local, timeout=WORKER_START_TIMEOUT)
            except TimeoutError:
                self.close()
                raise WorkerLost(f"--cluster local:{spec.local}: its worker processes did "
                                 f"not start within {WORKER_START_TIMEOUT:g} s") from None
            dashboard = "off" if self.dashboard is None else self._dashboard_link(client)
            self.log(f"Dask LocalCluster: {spec.local} worker processes x 1 thread, "
                     f"scheduler {cluster.scheduler_address}, dashboard {dashboard}")
        else:
            address = spec.address
            try:
                if address.endswith(".json") and Path(address).is_file():
                    client = Client(scheduler_file=address, timeout=CONNECT_TIMEOUT)
                else:
                    _probe(address)  # fail fast: a Client that cannot connect lingers
                    client = Client(address, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as e:
                raise OSError(f"--cluster {address}: cannot connect to a Dask scheduler "
                              f"({e})") from None
            self._owned.insert(0, client)
            self._client = client
            self.log(f"Dask cluster {client.scheduler.address}: {self.workers} workers, "
                     f"dashboard {self._dashboard_link(client)}")
        self._client = client
        return self

    @staticmethod
    def _dashboard_link(client) -> str:
        try:
            link = client.dashboard_link
        except Exception:  # noqa: BLE001 - a dashboard is a convenience, never an error
            link = None
        if not link:
            return "unavailable"
        try:
            import bokeh  # noqa: F401  (the dashboard's pages need it)
        except ImportError:
            return f"{link} (its pages need bokeh: {INSTALL_HINT})"
        return link

    def close(self) -> None:
        """Release what the engine started (a LocalCluster stops its workers)."""
        owned, self._owned = self._owned, []
        for thing in owned:
            with contextlib.suppress(Exception):
                thing.close()
        if owned:
            self._client = None

    def __enter__(self) -> Engine:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def workers(self) -> int:
        """How many tasks can run at once: local processes, or the cluster's worker threads."""
        if self._client is None:
            return self.jobs
        info = self._client.scheduler_info(n_workers=-1)
        return max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))

    def describe(self) -> str:
        if self._client is not None:
            return f"dask {self._client.scheduler.address} ({self.workers} workers)"
        return f"joblib, {self.jobs} process{'es' if self.jobs > 1 else ''}"

    # ------------------------------------------------------------ mapping

    def imap_unordered(self, fn: Callable, items: Iterable, *, shared: tuple = (),
                       chunk: int = 1, progress: bool | None = None, desc: str | None = None,
                       unit: str = "task", initial: int = 0) -> Iterator:
        """``fn(*shared, *item)`` for every item (a tuple of arguments), as tasks finish.

        ``chunk`` items make one task; ``shared`` arguments are sent to each
        worker once on a cluster. The progress bar (``initial`` items already
        done; ``progress`` None: the engine's :attr:`progress`) counts finished items
        across all workers.
        """
        for _, results in self._run(fn, items, shared, chunk, progress, desc, unit, initial):
            yield from results

    def imap(self, fn: Callable, items: Iterable, *, shared: tuple = (), chunk: int = 1,
             progress: bool | None = None, desc: str | None = None,
             unit: str = "task") -> Iterator:
        """Like :meth:`imap_unordered`, but in the order of ``items`` (each result as soon
        as it and every result before it are in)."""
        parts, following = {}, 0
        for index, results in self._run(fn, items, shared, chunk, progress, desc, unit, 0):
            parts[index] = results
            while following in parts:
                yield from parts.pop(following)
                following += 1

    def map(self, fn: Callable, items: Iterable, *, shared: tuple = (), chunk: int = 1,
            progress: bool | None = None, desc: str | None = None, unit: str = "task") -> list:
        """Every result of :meth:`imap`, as a list in the order of ``items``."""
        return list(self.imap(fn, items, shared=shared, chunk=chunk, progress=progress,
                              desc=desc, unit=unit))

    def _run(self, fn, items, shared, chunk, progress, desc, unit, initial):
        from tqdm import tqdm

        progress = self.progress if progress is None else progress
        items = [tuple(item) for item in items]
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        chunks = [items[i:i + chunk] for i in range(0, len(items), chunk)]
        shared = tuple(shared)
        with tqdm(total=initial + len(items), initial=initial, desc=desc, unit=unit,
                  disable=not progress, dynamic_ncols=True) as bar:
            if not chunks:
                return
            if self.distributed:
                self.start()
                source = self._dask(fn, shared, chunks)
            elif self.jobs == 1 or len(chunks) == 1:
                source = ((i, _call(fn, shared, c)) for i, c in enumerate(chunks))
            else:
                source = self._joblib(fn, shared, chunks)
            for index, results in source:
                bar.update(len(results))
                yield index, results

    def _joblib(self, fn, shared, chunks):
        from joblib import Parallel, delayed

        # loky retires a worker whose memory grew (Drake's caches do) and starts a new
        # one; no task is lost (a task that dies raises TerminatedWorkerError), but its
        # manager thread says so on every command's terminal. Not a result: hidden.
        warnings.filterwarnings("ignore", message="A worker stopped while some jobs",
                                category=UserWarning)

        tasks = [delayed(_call_indexed)(fn, shared, i, c) for i, c in enumerate(chunks)]
        try:
            parallel = Parallel(n_jobs=self.jobs, return_as="generator_unordered")
        except ValueError:  # "Backend ... does not support return_as=generator_unordered"
            # Backends without result generators (multiprocessing, Ray's) run in batches.
            for start in range(0, len(tasks), self.jobs):
                yield from Parallel(n_jobs=self.jobs)(tasks[start:start + self.jobs])
            return
        yield from parallel(tasks)

    def _dask(self, fn, shared, chunks):
        from distributed import KilledWorker, as_completed

        client = self._client
        # The shared arguments as one task's result, not scattered data: if the worker
        # holding them dies, the scheduler recomputes them from the task.
        held = client.submit(_identity, shared, pure=False) if shared else ()
        futures = {client.submit(_call, fn, held, c, pure=False, retries=self.retries): i
                   for i, c in enumerate(chunks)}
        try:
            for future, results in as_completed(futures, with_results=True):
                yield futures.pop(future), results
        except KilledWorker as e:
            raise WorkerLost(f"a task's worker died too often for the Dask scheduler to "
                             f"retry it ({e.args[0] if e.args else e}); cells already "
                             f"checkpointed are kept: rerun to resume") from None
        finally:
            pending = list(futures)
            if pending:
                with contextlib.suppress(Exception):
                    client.cancel(pending)
            if shared:
                with contextlib.suppress(Exception):
                    held.release()


@contextlib.contextmanager
def engine(jobs: int = 1, cluster=None, **kwargs) -> Iterator[Engine]:
    """An :class:`Engine` for ``jobs``/``cluster``; an Engine given as ``cluster`` is
    used as it is (and left open), so nested calls share one cluster."""
    if isinstance(cluster, Engine):
        yield cluster
        return
    with Engine(jobs, cluster, **kwargs) as e:
        yield e


# ---------------------------------------------------------------- command line


def add_arguments(parser: argparse.ArgumentParser, *, jobs_default: int = 1,
                  what: str = "tasks") -> None:
    """``--jobs N`` and ``--cluster ADDRESS|local:N`` (read back with :func:`from_args`)."""
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help=f"local worker processes for the {what} "
                             f"(default {jobs_default}; not with --cluster)")
    parser.add_argument("--cluster", metavar="ADDRESS|local:N",
                        help="run on Dask: a scheduler address (tcp://host:8786 or a "
                             "scheduler.json file) or local:N, a LocalCluster of N worker "
                             f"processes (needs {INSTALL_HINT})")
    parser.set_defaults(_jobs_default=jobs_default)


def from_args(args: argparse.Namespace, *, progress: bool = False) -> Engine:
    """The (not yet started) Engine of ``--jobs``/``--cluster`` (its maps showing progress
    bars if ``progress``); ValueError on bad values, OSError if the scheduler of
    ``--cluster ADDRESS`` cannot be reached."""
    jobs = args.jobs
    if jobs is not None and args.cluster is not None:
        raise ValueError("give --jobs (local processes) or --cluster (Dask), not both")
    if jobs is None:
        jobs = getattr(args, "_jobs_default", 1)
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    engine = Engine(jobs, args.cluster, progress=progress)
    engine.check()
    return engine

