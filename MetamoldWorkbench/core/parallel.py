"""Worker processes for the independent parts of a stage (issue 21): the tubeness sweeps,
the moldability distances of each direction, the document's coarsened bodies.

Plain ``python -c`` processes talking pickle over pipes, not multiprocessing: its spawn
runs the caller's main script again in every worker, and its fork would copy the locks of
the OpenCL threads the engine has by then. A worker gets the stage's shared data once, then
tasks; each result comes back as soon as it is done. The tasks are independent, so the
result does not depend on the number of workers.

A worker takes a third to half a second to start (Python, numpy, its function's module).
:func:`prestart` starts a stage's workers ahead, while an earlier stage leaves a CPU idle
(prepare's remeshing is single-threaded): the next Pool of that function takes them.
"""
import atexit
import os
import pickle
import queue
import subprocess
import sys
import threading

from .errors import MetamoldError

#: most workers a stage starts, whatever the machine
MAX_WORKERS = 4


def workers_for(tasks, minimum):
    """Workers for ``tasks`` tasks: one per CPU this process may use (at most MAX_WORKERS),
    or 0 (run here) below ``minimum`` tasks (a worker costs about a second to start), with
    one CPU, or under an interpreter that is not Python's (FreeCAD's would start FreeCADs)."""
    if tasks < minimum or not os.path.basename(sys.executable).lower().startswith("python"):
        return 0
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:      # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    return min(cpus, MAX_WORKERS) if cpus > 1 else 0


#: function name -> processes started by :func:`prestart`, not yet taken by a Pool
_SPARE = {}


def _start(function, warm=()):
    """A worker process for ``function``: it imports it (and the modules ``warm``) now,
    then waits for its shared data."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    code = "from MetamoldWorkbench.core.parallel import _worker_main; _worker_main()"
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE)
    Pool._send(p, (function, tuple(warm)))
    return p


def prestart(function, warm=()):
    """Start the workers the next Pool of ``function`` will want (:func:`workers_for`), so
    that their start overlaps the work before it; none where no Pool would start any.
    Workers no Pool takes are ended when this process exits."""
    want = workers_for(1, 0)
    if want < 2:
        return
    procs = _SPARE.setdefault(function, [])
    procs[:] = [p for p in procs if p.poll() is None]
    try:
        while len(procs) < want:
            procs.append(_start(function, warm))
    except (OSError, MetamoldError):     # a worker will be started when it is wanted
        pass


def _end_spares():
    for procs in _SPARE.values():
        for p in procs:
            p.kill()
            p.wait()
    _SPARE.clear()


atexit.register(_end_spares)


class Pool:
    """``workers`` processes that call ``function`` ("module:name") as
    ``function(*shared, *task)``; use as a context manager. Fewer than two workers: the
    tasks run here, one after another, and their exceptions are raised as they are."""

    def __init__(self, workers, function, shared):
        self.procs = []
        self._pending = 0
        self._local = None
        spare = [p for p in _SPARE.pop(function, []) if p.poll() is None]
        keep = int(workers) if int(workers) >= 2 else 0
        for p in spare[keep:]:      # more than this pool wants
            p.kill()
            p.wait()
        spare = spare[:keep]
        if int(workers) < 2:
            self._local = (_function(function), tuple(shared))
            return
        try:
            self.procs = spare
            while len(self.procs) < int(workers):
                self.procs.append(_start(function))
            for p in self.procs:
                self._send(p, tuple(shared))
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _send(p, obj):
        try:
            pickle.dump(obj, p.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            p.stdin.flush()
        except OSError as exc:      # it died before reading: an import failed, say
            raise MetamoldError(f"a worker process stopped ({exc!r}); its message, if any, "
                                "is above; run the design again", exit_code=3) from None

    def map(self, tasks):
        """Yields (task index, result) in the order the tasks are done; task i runs on
        worker i mod W."""
        if self._local is not None:
            function, shared = self._local
            for i, task in enumerate(tasks):
                yield i, function(*shared, *task)
            return
        done = queue.Queue()
        W = len(self.procs)

        def read(p, count):
            try:
                for _ in range(count):
                    done.put(pickle.load(p.stdout))
            except Exception as exc:        # a worker that died: EOFError
                done.put(exc)
        readers = []
        for w, p in enumerate(self.procs):
            mine = list(range(w, len(tasks), W))
            self._send(p, [(i, tasks[i]) for i in mine])
            readers.append(threading.Thread(target=read, args=(p, len(mine)), daemon=True))
            readers[-1].start()
        self._pending = len(tasks)
        for _ in range(len(tasks)):
            item = done.get()
            if isinstance(item, Exception):
                raise MetamoldError(f"a worker process stopped ({item!r}); its message, if "
                                    "any, is above; run the design again", exit_code=3)
            if isinstance(item, tuple) and len(item) == 5 and item[0] == "error":
                _, _, kind, message, code = item
                if kind == "MemoryError":
                    raise MemoryError(message)
                raise MetamoldError(message if code is not None else
                                    f"a worker process failed: {kind}: {message}",
                                    exit_code=code if code is not None else 3)
            self._pending -= 1
            yield item
        for t in readers:
            t.join()

    def close(self):
        """Ends the workers: at once when tasks are still pending (the caller left ``map``
        on an error or an interrupt), else once they have read the end of their input."""
        for p in self.procs:
            if self._pending:
                p.kill()
            try:
                p.stdin.close()
            except OSError:
                pass
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _function(name):
    """The function named "module:name"."""
    import importlib
    module, attr = name.split(":")
    return getattr(importlib.import_module(module), attr)


def _worker_main():
    """A Pool worker: (function, shared), then lists of (i, task) until its input ends."""
    import signal
    # Ctrl-C reaches the whole process group: the parent says it in one line, not each worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the results go over a copy of stdout; anything a library prints goes to stderr
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    try:
        name, warm = pickle.load(inp)
        function = _function(name)
        for module in warm:
            try:
                __import__(module)
            except ImportError:     # the function imports it when it needs it
                pass
        shared = pickle.load(inp)
    except EOFError:        # a spare worker no Pool took
        return
    while True:
        try:
            tasks = pickle.load(inp)
        except EOFError:
            return
        for i, task in tasks:
            try:
                result = (i, function(*shared, *task))
            except Exception as exc:
                result = ("error", i, exc.__class__.__name__, str(exc),
                          getattr(exc, "exit_code", None) if isinstance(exc, MetamoldError)
                          else None)
            pickle.dump(result, out, protocol=pickle.HIGHEST_PROTOCOL)
            out.flush()
