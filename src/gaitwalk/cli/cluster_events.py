"""A Dask scheduler plugin that tells a batch's client what the scheduler does with its jobs.

It is sent to the scheduler by value (cloudpickle), so the scheduler needs Dask only, not
gaitwalk; it imports nothing else. For every task of the batch (keys ``PREFIX-TASK``) it logs an
event on the batch's topic: ``start`` when the task is given to a worker (with the worker's
address) and ``requeue`` when it is taken back (its worker died or left). How a task ended, the
batch learns from its future.
"""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import SchedulerPlugin


class BatchEvents(SchedulerPlugin):
    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.name = prefix
        self.scheduler: Any = None

    async def start(self, scheduler: Any) -> None:
        self.scheduler = scheduler

    def transition(self, key: Any, start: str, finish: str, *args: Any, **kwargs: Any) -> None:
        if not (isinstance(key, str) and key.startswith(self.prefix)):
            return
        task = int(key.rsplit("-", 1)[1])
        if finish == "processing":
            state = self.scheduler.tasks.get(key)
            worker = state.processing_on.address if state is not None and state.processing_on is not None else None
            self.scheduler.log_event(self.prefix, {"event": "start", "task": task, "worker": worker})
        elif start == "processing" and finish not in ("memory", "erred"):
            self.scheduler.log_event(self.prefix, {"event": "requeue", "task": task})
