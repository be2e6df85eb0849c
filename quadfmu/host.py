"""Hosting FMUs in this process through fmpy: the one FMI logger, instances, and scenario runs.

Used by quadfmu's scenario runner and sweeps (ScenarioHost below) and by mavbridge (mavbridge/hosting.py
steps its instances through instantiate() and free_instance() and reads their messages here).

pythonfmu slaves run in the host's interpreter and import their code through sys.path and
sys.modules, so a process should extract an FMU once and keep reusing that folder; an
instance is re-used across runs with fmi2Reset. FMU log messages (the reason of an
fmi2Discard) arrive only with logging on, through a C callback: fmpy's native logger proxy
keeps a global pointer to the last callback it was given, so this module keeps one callback
alive for the whole process, routes its messages by instance name, and re-points the proxy at
it (arm) before the calls whose messages it needs.

The tests keep a host of their own (tests/fmuhost.py) on purpose: they check the FMU through
plain fmpy calls, independent of the product code under test.
"""

from __future__ import annotations

import atexit
import hashlib
import math
import shutil
import threading
from collections import deque
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


@dataclass(frozen=True)
class LogMessage:
    status: int
    category: str
    text: str

    def __str__(self) -> str:
        return f"[{STATUS.get(self.status, self.status)}] {self.text}"


class RunError(RuntimeError):
    """A simulation did not reach its stop time; carries the FMU's logged reason."""

    def __init__(self, message: str, messages: tuple[LogMessage, ...] = (), time: float = math.nan,
                 result: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.messages = messages
        self.time = time
        self.result = result  # what was computed up to `time`, when known


class _ProcessLogger:
    """The one FMI logger callback of this process (never garbage-collected).

    Messages are kept per instance name (the last MAX_MESSAGES of each). arm() points fmpy's
    native proxy at it; release() points the proxy at fmpy's printing logger again (through a
    callback kept alive here), so that other fmpy users in the process that rely on fmpy's
    default logger find a live one.
    """

    MAX_MESSAGES = 10_000

    def __init__(self) -> None:
        from fmpy.fmi2 import printLogMessage

        self._logs: dict[str, deque[LogMessage]] = {}
        self._thunk = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._print_thunk = fmi2CallbackLoggerTYPE(printLogMessage)
        self._print_callbacks = fmi2CallbackFunctions()
        self.arm()

    def _log(self, env, instance, status, category, message) -> None:
        try:
            decode = lambda b: b.decode("utf-8", "replace") if isinstance(b, bytes) else (b or "")  # noqa: E731
            log = self._logs.get(decode(instance))
            if log is None:
                log = self._logs[decode(instance)] = deque(maxlen=self.MAX_MESSAGES)
            log.append(LogMessage(int(status), decode(category), decode(message)))
        except Exception:  # noqa: BLE001 - never raise into C
            pass

    def arm(self) -> None:
        """Point fmpy's native proxy (a process global) at this callback."""
        from fmpy.logging import addLoggerProxy

        self.callbacks.logger = self._thunk
        addLoggerProxy(byref(self.callbacks))

    def release(self) -> None:
        """Point the proxy at fmpy's own printing logger again."""
        from fmpy.logging import addLoggerProxy

        self._print_callbacks.logger = self._print_thunk
        addLoggerProxy(byref(self._print_callbacks))

    def take(self, instance: str) -> tuple[LogMessage, ...]:
        """The messages of an instance since the last take, oldest first."""
        log = self._logs.get(instance)
        if not log:
            return ()
        out = tuple(log)
        log.clear()
        return out


_LOGGER: _ProcessLogger | None = None
_HOSTS: dict[str, ScenarioHost] = {}
_LOCK = threading.Lock()
_RUN_LOCK = threading.Lock()  # one simulation at a time per process: the logger is process-wide


def process_logger() -> _ProcessLogger:
    global _LOGGER
    if _LOGGER is None:
        _LOGGER = _ProcessLogger()
    return _LOGGER


def instantiate(unzipdir: str, model_description, instance_name: str) -> FMU2Slave:
    """An FMU2Slave of an extracted FMU, logging on, its messages kept under `instance_name`."""
    logger = process_logger()
    logger.arm()
    logger.take(instance_name)  # a new instance of that name starts with an empty log
    slave = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                      modelIdentifier=model_description.coSimulation.modelIdentifier, instanceName=instance_name)
    slave.instantiate(callbacks=logger.callbacks, loggingOn=True)
    return slave


def free_instance(slave: FMU2Slave | None) -> None:
    """Terminate and free an instance: fmpy frees only instances it made itself, and an instance
    merely dropped keeps its slave (about 160 kB) alive until the process ends."""
    if slave is None:
        return
    for release in (slave.terminate, slave.freeInstance):
        try:
            release()
        except Exception:  # noqa: BLE001 - the instance may be in any state; it is gone either way
            pass


def fmu_digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def host_for(path: str | Path) -> ScenarioHost:
    """This process's host of the FMU at `path` (keyed by content: a rebuilt file gets a new one)."""
    digest = fmu_digest(path)
    with _LOCK:
        host = _HOSTS.get(digest)
        if host is None:
            host = _HOSTS[digest] = ScenarioHost(path, digest)
        return host


def host_for_bytes(data: bytes, digest: str) -> ScenarioHost:
    """As host_for, for an FMU shipped as bytes (to a Dask worker that may not see the client's files)."""
    import tempfile

    with _LOCK:
        host = _HOSTS.get(digest)
        if host is None:
            folder = Path(tempfile.mkdtemp(prefix="quadfmu_worker_"))
            atexit.register(shutil.rmtree, folder, True)
            path = folder / f"quad-{digest}.fmu"
            path.write_bytes(data)
            host = _HOSTS[digest] = ScenarioHost(path, digest)
        return host


def host_stats() -> list[dict]:
    """What this process hosts: per FMU, its extraction folder and how often it was run and reset."""
    return [{"digest": h.digest, "unzipdir": h.unzipdir, "runs": h.runs, "instances": h.instances,
             "resets": h.resets} for h in _HOSTS.values()]


def error_reason(messages: tuple[LogMessage, ...]) -> str:
    """The FMU's own words for why it stopped: its first error message (the cause; later ones follow from it)."""
    errors = [m.text for m in messages if m.status >= 2 and m.category != "logAll" and m.text.strip()]
    if not errors:  # only tracebacks: their last line
        errors = [m.text.strip().splitlines()[-1] for m in messages if m.status >= 2 and m.text.strip()]
    return errors[0] if errors else ""


class ScenarioHost:
    """One extracted FMU and one FMU2Slave instance, reset (fmi2Reset) between runs."""

    INSTANCE = "quad"

    def __init__(self, path: str | Path, digest: str | None = None) -> None:
        self.path = Path(path)
        self.digest = digest or fmu_digest(path)
        self.unzipdir = fmpy.extract(str(self.path))
        atexit.register(shutil.rmtree, self.unzipdir, True)
        self.model_description = fmpy.read_model_description(self.unzipdir, validate=False)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.slave: FMU2Slave | None = None
        self.fresh = False  # instantiated or reset, not yet used
        self.runs = 0  # simulations started
        self.instances = 0  # FMU instances created (1 unless one broke)
        self.resets = 0  # fmi2Reset calls

    def _ready_instance(self) -> FMU2Slave:
        md = self.model_description
        if self.slave is not None and not self.fresh:
            try:
                self.slave.reset()
                self.resets += 1
                self.fresh = True
            except Exception:  # noqa: BLE001 - a broken instance is replaced, never reused
                self._drop()
        if self.slave is None:
            self.slave, self.fresh = instantiate(self.unzipdir, md, self.INSTANCE), True
            self.instances += 1
        return self.slave

    def _drop(self) -> None:
        slave, self.slave = self.slave, None
        free_instance(slave)

    def simulate(self, start_values: dict, inputs: np.ndarray | None, stop_time: float, output_interval: float,
                 output: list[str] | None = None, timeout: float | None = None,
                 step_finished=None) -> tuple[np.ndarray, tuple[LogMessage, ...]]:
        """Run once; returns (result, log messages). Raises RunError when the stop time is not reached."""
        with _RUN_LOCK:
            logger = process_logger()
            logger.arm()
            logger.take(self.INSTANCE)
            try:
                slave = self._ready_instance()
                self.fresh = False
                self.runs += 1
                result = fmpy.simulate_fmu(
                    self.unzipdir, model_description=self.model_description, fmu_instance=slave,
                    start_values=dict(start_values), input=inputs, stop_time=stop_time,
                    output_interval=output_interval, output=output, timeout=timeout, debug_logging=True,
                    step_finished=step_finished,
                )
            except FMICallException as error:
                messages = logger.take(self.INSTANCE)
                self._drop()
                raise RunError(error_reason(messages) or str(error), messages) from None
            except Exception as error:  # noqa: BLE001 - fmpy's own (bad start value...): the instance may be half set up
                messages = logger.take(self.INSTANCE)
                self._drop()
                raise RunError(f"{type(error).__name__}: {error}", messages) from None
            finally:
                logger.release()
            messages = logger.take(self.INSTANCE)
        reached = float(result["time"][-1]) if len(result) else 0.0
        if reached < stop_time - 1e-9 * max(1.0, stop_time):
            reason = error_reason(messages)
            if not reason and timeout is not None:
                reason = f"timed out after {timeout:g} s"
            raise RunError(f"stopped at t = {reached:.6g} s of {stop_time:g} s: {reason or 'no reason logged'}",
                           messages, reached, result)
        return result, messages
