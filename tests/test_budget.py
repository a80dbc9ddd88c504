"""Fitting the learning-rate decay into trainer.max_time (xview/training/budget.py)."""

from __future__ import annotations

import csv
import math
import os

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import timer as timer_module

from tests.conftest import train_cfg
from xview.errors import ConfigError
from xview.training import budget
from xview.training.budget import CosineLR, epochs_that_fit
from xview.training.loop import train


def _lrs(scheduler_cls, epochs: int, **kwargs) -> list[float]:
    opt = torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=2e-3)
    sched = scheduler_cls(opt, **kwargs)
    out = []
    for _ in range(epochs):
        out.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    return out


def test_cosine_lr_is_torchs_cosine_annealing_in_closed_form():
    ours = _lrs(CosineLR, 24, T_max=24, eta_min=1e-5)
    torchs = _lrs(torch.optim.lr_scheduler.CosineAnnealingLR, 24, T_max=24, eta_min=1e-5)
    assert ours == pytest.approx(torchs, rel=1e-9, abs=1e-15)
    assert ours[0] == 2e-3 and ours[12] == pytest.approx((2e-3 + 1e-5) / 2)
    # Past its horizon it stays at eta_min (torch's rises again).
    assert _lrs(CosineLR, 30, T_max=24)[24:] == [0.0] * 6


def _cos(p: float) -> float:
    return (1 + math.cos(math.pi * p)) / 2


def test_a_changed_horizon_goes_on_from_where_the_decay_is():
    """In Lightning's order: the epoch's step sets the next epoch's rate, then the callback changes the horizon."""
    opt = torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1.0)
    sched = CosineLR(opt, T_max=24)

    def epoch_end() -> None:
        opt.step()
        sched.step()

    for _ in range(3):  # epochs 0, 1, 2 ran at p = 0, 1/24, 2/24; the step has set epoch 3's rate
        epoch_end()
    sched.set_horizon(9)  # after epoch 2: epochs 3..8 cover what is left of the decay
    p2 = 2 / 24
    expected = [p2 + (1 - p2) * k / 7 for k in range(1, 8)]  # epochs 3..9 (9: past the horizon)
    lrs = [opt.param_groups[0]["lr"]]
    for _ in range(6):
        epoch_end()
        lrs.append(opt.param_groups[0]["lr"])
    assert lrs == pytest.approx([_cos(p) for p in expected])
    assert lrs[-1] == 0.0 and sched.progress == 1.0
    # The horizon and the progress are scheduler state, so a resumed fit keeps them.
    state = sched.state_dict()
    assert state["T_max"] == 9 and state["progress"] == 1.0 and state["T_max_built"] == 24


def test_a_horizon_can_grow_back_but_not_beyond_the_one_built():
    opt = torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1.0)
    sched = CosineLR(opt, T_max=12)
    opt.step()
    sched.step()  # end of epoch 0
    sched.set_horizon(6)  # epoch 1 at p = 1/6
    assert opt.param_groups[0]["lr"] == pytest.approx(_cos(1 / 6))
    opt.step()
    sched.step()  # end of epoch 1: epoch 2 at 2/6
    sched.set_horizon(20)  # grows back, but only to 12: epoch 2 at 1/6 + (5/6)/11
    assert sched.horizon == 12
    assert opt.param_groups[0]["lr"] == pytest.approx(_cos(1 / 6 + (5 / 6) / 11))


def test_cosine_lr_refuses_an_empty_decay():
    with pytest.raises(ConfigError, match="T_max=0"):
        CosineLR(torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1.0), T_max=0)


def test_epochs_that_fit():
    assert epochs_that_fit(3, 186.0, 1000.0) == 8  # five more epochs of 186 s in 1000 s
    assert epochs_that_fit(3, 186.0, 100.0) == 3  # not one more: end now
    assert epochs_that_fit(3, 186.0, -5.0) == 3
    with pytest.raises(ValueError):
        epochs_that_fit(3, 0.0, 100.0)  # a clock that did not move plans nothing


class _Clock:
    """A fake ``time`` module for xview.training.budget and Lightning's Timer: it moves only when :class:`Tick` says."""

    now = 0.0

    @classmethod
    def monotonic(cls) -> float:
        return cls.now


class Tick(L.Callback):
    """Each training batch takes ``seconds`` of the fake clock (validation, checkpoints: none)."""

    def __init__(self, seconds: float = 1.0):
        self.seconds = seconds

    def on_train_batch_end(self, *args, **kwargs) -> None:
        budget.time.now += self.seconds  # the clock the test installed (Hydra imports this module again, with its own _Clock)


def test_a_fit_short_of_time_ends_after_the_epochs_that_fit_with_its_decay_done(data_dir, tmp_path, monkeypatch):  # noqa: F811
    """The cpu_ hybrid recipe through Hydra: 500 epochs asked, 15 s allowed at 2 s an epoch (a fake clock): 7 epochs, decayed within them.

    The tiny dataset has 8 training pairs, 4 a batch (train_cfg): 2 batches, 2 fake seconds an epoch.
    """
    monkeypatch.setattr(_Clock, "now", 0.0)
    monkeypatch.setattr(budget, "time", _Clock)
    monkeypatch.setattr(timer_module, "time", _Clock)
    common = (
        "experiment=cpu_camera_hybrid",
        "trainer.precision=32-true",
        "trainer.max_time=00:00:00:15",
        "test=false",
        "logger=csv",
        "+callbacks.tick._target_=tests.test_budget.Tick",
    )
    cfg = train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=500")
    assert cfg.model.scheduler._target_ == "xview.training.budget.CosineLR" and cfg.model.scheduler.T_max == 500
    train(cfg)
    ckpt = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    # After epoch k (2 s each, margin 1.05) 15 − 2(k+1) s are left: (k+1) + floor(that / 2.1) = 7 epochs every time.
    assert ckpt["loops"]["fit_loop"]["epoch_progress"]["current"]["processed"] == 7
    sched = ckpt["lr_schedulers"][0]
    assert sched["T_max"] == 7 and sched["last_epoch"] == 7 and sched["progress"] == 1.0
    # The rate each epoch ran at (LearningRateMonitor): the decay of a 7-epoch fit, from the first epoch's end on.
    rows = list(csv.DictReader(open(next((tmp_path / "csv").rglob("metrics.csv")))))
    lrs = [float(r["lr-AdamW"]) for r in rows if r.get("lr-AdamW")]
    assert lrs == pytest.approx([cfg.model.optimizer.lr * _cos(e / 7) for e in range(7)])
    # last.ckpt is the last epoch's (callbacks.last_checkpoint), whether or not that epoch improved.
    assert ckpt["epoch"] == max(int(r["epoch"]) for r in rows if r["epoch"]) == 6
    # The decay's length is part of what the fit learns: a resume with another epoch count is refused, naming it.
    with pytest.raises(ConfigError, match=r"model\.scheduler\.T_max: 500 -> 600"):
        train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=600", "ckpt_path=last"))
    # The same count: the saved plan holds, and the finished fit trains no further.
    train(train_cfg(data_dir, tmp_path, *common, "trainer.max_epochs=500", "ckpt_path=last"))
    assert torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["global_step"] == ckpt["global_step"]


def test_an_epoch_that_shared_the_cores_is_logged_and_warned_of_once(caplog):
    from types import SimpleNamespace

    logged = {}
    module = SimpleNamespace(log=lambda name, value, **_: logged.__setitem__(name, value))
    trainer = SimpleNamespace(train_dataloader=SimpleNamespace(num_workers=0), current_epoch=3)
    cb = budget.EpochBudget()
    threads = max(1, min(torch.get_num_threads(), os.cpu_count() or 1))
    with caplog.at_level("WARNING", logger="xview.training.budget"):
        cb._cpu_share(trainer, module, cpu_s=100.0 * threads, wall_s=100.0)  # every thread busy: alone
        assert logged["budget/cpu_share"] == pytest.approx(1.0) and not caplog.records
        cb._cpu_share(trainer, module, cpu_s=40.0 * threads, wall_s=100.0)  # 40 %: another process took the rest
        cb._cpu_share(trainer, module, cpu_s=30.0 * threads, wall_s=100.0)
    assert logged["budget/cpu_share"] == pytest.approx(0.3)
    assert len(caplog.records) == 1 and "epoch 3 had 40 %" in caplog.records[0].getMessage()
    logged.clear()
    workers = SimpleNamespace(train_dataloader=SimpleNamespace(num_workers=2), current_epoch=0)
    cb._cpu_share(workers, module, cpu_s=1.0, wall_s=100.0)  # the workers' CPU is not this process's: nothing said
    assert not logged
