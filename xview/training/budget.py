"""Fitting a decaying learning-rate schedule into ``trainer.max_time``.

The cpu_ recipes decay their learning rate to zero over ``trainer.max_epochs``
epochs (:class:`CosineLR`), sized so that the fit ends within its
``trainer.max_time`` on the machine they were measured on. On a slower
machine (a CPU without bf16 instructions runs them in float32,
xview/training/precision.py, at about a third of the speed) ``max_time`` stops the fit
part-way through, its learning rate still high, and the model it leaves is
far from what the recipe gives.

:class:`EpochBudget` (``callbacks.epoch_budget``, on by default) plans
instead: after each epoch it measures how long that epoch took (the
validation included), works out how many epochs the time left allows, and,
when that is fewer than ``max_epochs``, ends the fit after them and shortens
the schedule's horizon to match, so the decay still reaches its end. On a
machine fast enough for the recipe it does nothing. Without ``max_time``, or
with a scheduler that has no horizon (the paper presets' StepLR), it does
nothing either: ``max_time`` then stops the fit where it stops it.
"""

from __future__ import annotations

import logging
import math
import os
import time
from time import process_time as _cpu_time  # this process's CPU seconds, all its threads (not the fake clock a test installs)

import lightning as L
from lightning.pytorch.callbacks import Timer
from torch.optim.lr_scheduler import LRScheduler

from xview.errors import ConfigError

log = logging.getLogger(__name__)


class CosineLR(LRScheduler):
    """Cosine decay from each base learning rate to ``eta_min`` over ``T_max`` epochs (stepped per epoch), then ``eta_min``.

    The learning rate of epoch ``e`` is
    ``eta_min + (base − eta_min)·(1 + cos(π·p_e))/2``, where the progress
    ``p_e`` goes from 0 to 1: each epoch adds an equal share of the progress
    still left over the epochs still left, so with a fixed ``T_max``
    ``p_e = e/T_max``, the values of ``torch.optim.lr_scheduler.CosineAnnealingLR``
    (which would rise again past ``T_max``). :meth:`set_horizon` changes
    ``T_max`` mid-run (:class:`EpochBudget`), never beyond the one it was built
    with, and the decay goes on from where it is, without a jump.
    """

    def __init__(self, optimizer, T_max: int, eta_min: float = 0.0, last_epoch: int = -1):
        if not isinstance(T_max, int) or T_max < 1:
            raise ConfigError(f"model.scheduler.T_max={T_max}: the decay's length in epochs must be >= 1 (it follows trainer.max_epochs)")
        self.T_max = self.T_max_built = T_max
        self.eta_min = float(eta_min)
        self.progress, self._progress_prev, self._progress_epoch = 0.0, 0.0, 0
        super().__init__(optimizer, last_epoch)

    def _share(self, progress: float, epoch: int) -> float:
        """The progress after epoch ``epoch``, from ``progress`` at its start."""
        left = self.T_max - epoch
        return 1.0 if left <= 1 else progress + (1.0 - progress) / left

    def _rates(self) -> list[float]:
        f = (1 + math.cos(math.pi * self.progress)) / 2
        return [self.eta_min + (base - self.eta_min) * f for base in self.base_lrs]

    def get_lr(self) -> list[float]:
        while self._progress_epoch < self.last_epoch:
            self._progress_prev = self.progress
            self.progress = self._share(self.progress, self._progress_epoch)
            self._progress_epoch += 1
        return self._rates()

    @property
    def horizon(self) -> int:
        return self.T_max

    def set_horizon(self, epochs: int) -> None:
        """End the decay after ``epochs`` epochs of the fit (at most the ``T_max`` it was built with).

        Lightning steps an epoch scheduler on an epoch's last batch, before the
        callbacks' ``on_train_epoch_end``: the rate that step set, for the
        epoch about to start, is worked out again with the new horizon.
        """
        self.T_max = min(max(int(epochs), 1), self.T_max_built)
        if self._progress_epoch > 0:
            self.progress = self._share(self._progress_prev, self._progress_epoch - 1)
            rates = self._rates()
            for group, lr in zip(self.optimizer.param_groups, rates):
                group["lr"] = lr
            self._last_lr = rates


def epochs_that_fit(done: int, epoch_s: float, remaining_s: float) -> int:
    """The epochs a fit can have completed before its time runs out: ``done`` plus the whole epochs of ``epoch_s`` in ``remaining_s``."""
    if not epoch_s > 0:
        raise ValueError(f"epochs_that_fit: an epoch of {epoch_s} s")
    return done + max(int(remaining_s // epoch_s), 0)


class EpochBudget(L.Callback):
    """Ends a fit after the last epoch that ``trainer.max_time`` allows, and ends its :class:`CosineLR` decay there too.

    After each training epoch the mean wall time of the epochs so far (each
    from the end of the one before: validation and checkpoints included; the
    first left out once there are others, as it warms up) and the Timer's
    time remaining give the epochs that still fit (:func:`epochs_that_fit`).
    ``trainer.fit_loop.max_epochs`` and every scheduler's horizon
    (:meth:`CosineLR.set_horizon`) become that count, never more than the
    configured ``max_epochs``; the count is revised after every epoch. A
    resumed fit starts from the horizon its scheduler saved. A fit without
    ``max_time``, or whose schedulers have no horizon, is left alone, and so
    is an epoch that ``max_time`` (or early stopping) already stopped.

    A fit bounded by wall time needs the cores to itself: each epoch's share of
    its threads' time that this process got (``budget/cpu_share``, where the
    data loads in the main process) is logged, and a warning says when another
    process took much of it (below ``CONTENDED``), since the plan then has fewer epochs.
    """

    CONTENDED = 0.6

    def __init__(self, margin: float = 1.05):
        if not margin > 0:
            raise ConfigError(f"callbacks.epoch_budget.margin={margin}: must be > 0 (an epoch is planned as margin × the mean wall time of the epochs so far)")
        self.margin = float(margin)
        self._configured: int | None = None
        self._mark: float | None = None
        self._epochs_s: list[float] = []
        self._cpu_mark: float | None = None
        self._warned = False

    @staticmethod
    def _timer(trainer: L.Trainer) -> Timer | None:
        return next((c for c in trainer.callbacks if isinstance(c, Timer) and c.time_remaining() is not None), None)

    @staticmethod
    def _horizons(trainer: L.Trainer) -> list:
        return [cfg.scheduler for cfg in trainer.lr_scheduler_configs if hasattr(cfg.scheduler, "set_horizon")]

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._configured = trainer.fit_loop.max_epochs
        self._epochs_s, self._mark, self._cpu_mark = [], time.monotonic(), _cpu_time()
        horizons = self._horizons(trainer)
        planned = [s.horizon for s in horizons if s.horizon < s.T_max_built]  # a resumed fit's plan, saved with its scheduler
        if self._timer(trainer) is not None and planned and self._configured is not None and self._configured > 0:
            trainer.fit_loop.max_epochs = min(self._configured, *planned)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        timer, horizons, configured = self._timer(trainer), self._horizons(trainer), self._configured
        if timer is None or not horizons or self._mark is None or configured is None or configured < 0 or trainer.should_stop:
            return
        now, cpu = time.monotonic(), _cpu_time()
        self._epochs_s.append(now - self._mark)
        self._cpu_share(trainer, pl_module, cpu - (self._cpu_mark or cpu), now - self._mark)
        self._mark, self._cpu_mark = now, cpu
        steady = self._epochs_s[1:] or self._epochs_s  # the first epoch also warms up (allocations, caches)
        epoch_s = self.margin * sum(steady) / len(steady)
        if not epoch_s > 0:  # a clock that did not move: nothing to plan by
            return
        done = trainer.current_epoch + 1
        planned = max(min(epochs_that_fit(done, epoch_s, timer.time_remaining("train")), configured), done)
        planned = int(trainer.strategy.broadcast(planned))  # every rank stops after the same epoch
        if planned != trainer.fit_loop.max_epochs:
            log.warning(
                "trainer.max_time: at %.0f s an epoch, %d of trainer.max_epochs=%d epochs fit; "
                "the fit ends after epoch %d and its learning-rate decay with it (callbacks.epoch_budget)",
                epoch_s,
                planned,
                configured,
                planned,
            )
            trainer.fit_loop.max_epochs = planned
        for scheduler in horizons:
            if min(planned, scheduler.T_max_built) != scheduler.horizon:
                scheduler.set_horizon(planned)
        pl_module.log("budget/epochs", float(planned), on_epoch=True, logger=True)

    def _cpu_share(self, trainer: L.Trainer, pl_module: L.LightningModule, cpu_s: float, wall_s: float) -> None:
        """Log the epoch's CPU share (its CPU seconds over wall seconds × threads) and warn once if others took much of it."""
        loader = getattr(trainer, "train_dataloader", None)
        if not wall_s > 0 or getattr(loader, "num_workers", 0):  # workers' CPU time is not this process's: no share to tell
            return
        import torch

        threads = max(1, min(torch.get_num_threads(), os.cpu_count() or 1))
        share = cpu_s / (wall_s * threads)
        pl_module.log("budget/cpu_share", float(share), on_epoch=True, logger=True)
        if share < self.CONTENDED and not self._warned:
            self._warned = True
            log.warning(
                "epoch %d had %.0f %% of its %d threads' time: another process shares the cores, and a fit bounded by trainer.max_time "
                "plans fewer epochs (give a fit the machine: docs/TRAINING.md)",
                trainer.current_epoch,
                100.0 * share,
                threads,
            )
