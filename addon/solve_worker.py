"""The solve on a thread of its own, so that Blender's main thread only polls and redraws.

A single solver step can take seconds (a hemi-cube sweep over all patches); numpy and Embree
release the GIL in their heavy work, so the UI stays live meanwhile. The final result's evaluation
(minutes where the plan gathers at every corner) runs here too, in steps, with its own progress.
While the thread runs, only it touches the solver: between two steps it posts what the main thread
may read (the progress, a preview's values when asked, and at the end the result),
and the main thread never reads the solver's arrays, which a step may be resizing. bpy data is never
touched here: the main thread writes what the worker posts.
"""
import dataclasses
import inspect
import threading
import time

PREVIEW_SHARE = 4.0   # solve time between two previews, in units of a preview's cost


class SolveWorker:
    """Steps `solver` until it has finished or stop() is called, then calls final(solver) once.

    final may return a generator (the evaluation of the final result in bounded steps): the worker
    runs it here, posting each Progress it yields as `progress`, and its return value is the final
    value; it is the generator's to see a stop (stopped) between its steps and decide what to keep.
    preview(solver) -> values is called between steps after request_preview(); take_preview()
    hands the values to the main thread. An exception in a step, a preview or the final call ends
    the thread; poll() raises it on the main thread."""

    def __init__(self, solver, *, preview=None, final=None, seconds=0.1):
        self.solver = solver
        self.seconds = seconds
        self._preview, self._final = preview, final
        self._lock = threading.Lock()        # guards what the two threads hand each other
        self._progress, self._progress_at = solver.progress, time.perf_counter()
        self._preview_wanted, self._preview_values = False, None
        self._preview_cost, self._preview_done_at = 0.0, -1e9
        self._stop = False
        self.error = None
        self.final_value = None
        self.steps = 0                       # solver steps completed
        self.step_started = None             # perf_counter() when the current step began, else None
        self._thread = threading.Thread(target=self._run, name="radiosity-solve", daemon=True)
        self._thread.start()

    # -- the worker thread
    def _run(self):
        solver = self.solver
        try:
            while not self._stop:
                self.step_started = time.perf_counter()
                finished = solver.step(self.seconds)
                self.step_started = None
                self.steps += 1
                progress = solver.progress
                now = time.perf_counter()
                with self._lock:
                    self._progress, self._progress_at = progress, now
                    # a preview costs the solve time: at most a fifth of it goes to previews
                    wanted = self._preview_wanted and self._preview is not None \
                        and now - self._preview_done_at >= PREVIEW_SHARE * self._preview_cost
                if finished:
                    break
                if wanted:   # between two steps: the solver is ours and consistent
                    values = self._preview(solver)
                    done_at = time.perf_counter()
                    self._preview_cost, self._preview_done_at = done_at - now, done_at
                    with self._lock:
                        self._preview_values, self._preview_wanted = values, False
            if self._final is not None:
                value = self._final(solver)
                if inspect.isgenerator(value):
                    value = self._run_final(value)
                self.final_value = value
        except Exception as e:  # noqa: BLE001  (handed to the main thread, which words it for the user)
            self.error = e
        finally:
            self.step_started = None

    def _run_final(self, steps):
        while True:
            self.step_started = time.perf_counter()
            try:
                progress = next(steps)
            except StopIteration as stop:
                return stop.value
            finally:
                self.step_started = None
            if dataclasses.is_dataclass(progress):
                with self._lock:
                    self._progress, self._progress_at = progress, time.perf_counter()

    # -- the main thread
    def poll(self):
        """True once the thread has ended (solved, stopped or failed: then its error is raised)."""
        if self._thread.is_alive():
            return False
        if self.error is not None:
            raise self.error
        return True

    @property
    def running(self):
        return self._thread.is_alive()

    @property
    def progress(self):
        """The solver's progress after its last step, its clock and ETA moved on to now."""
        with self._lock:
            p, at = self._progress, self._progress_at
        if not dataclasses.is_dataclass(p):
            return p
        since = time.perf_counter() - at
        eta = None if p.eta is None else max(float(p.eta) - since, 0.0)
        return dataclasses.replace(p, elapsed=p.elapsed + since, eta=eta)

    @property
    def in_step_for(self):
        """Seconds the worker has been inside its current step (0 between steps)."""
        started = self.step_started
        return 0.0 if started is None else max(time.perf_counter() - started, 0.0)

    def request_preview(self):
        with self._lock:
            self._preview_wanted = True

    def take_preview(self):
        """The values of the last preview asked for, once (None until the worker has made them)."""
        with self._lock:
            values, self._preview_values = self._preview_values, None
        return values

    @property
    def stopped(self):
        """True once stop() was called (a final generator checks it between its steps)."""
        return self._stop

    def stop(self):
        """Esc: the worker stops after its current step (the solver is told at once, so a step that
        checks it can end early) and still calls final()."""
        self._stop = True
        if hasattr(self.solver, "cancel"):
            self.solver.cancel()

    def join(self, timeout=None):
        self._thread.join(timeout)
        return not self._thread.is_alive()
