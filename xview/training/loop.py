"""The training run behind ``train.py``: instantiate from config, fit, test on the best checkpoint.

Kept importable (tests, benchmarks) and separate from the thin Hydra entry point.
"""

from __future__ import annotations

import logging
import shlex
import time
from pathlib import Path
from typing import Any

import hydra
import hydra.errors
import lightning as L
from lightning.fabric.utilities.exceptions import MisconfigurationException
from omegaconf import DictConfig, OmegaConf, open_dict

from xview.cli import run_task
from xview.errors import ConfigError, DataError, DataNotFoundError, UserError
from xview.io import atomic_write_bytes, read_json, write_json
from xview.provenance import code_version
from xview.sim.generate import config_diff
from xview.training.precision import trainer_precision

log = logging.getLogger(__name__)

#: Keys a resumed run may change: where and how long it runs, not what it learns.
RUNTIME_KEYS = (
    "ckpt_path", "train", "test", "tags", "paths", "hydra",
    "data.num_workers", "data.pin_memory", "data.generate",
    "trainer.max_epochs", "trainer.min_epochs", "trainer.accelerator", "trainer.devices", "trainer.num_nodes",
    "trainer.strategy", "trainer.log_every_n_steps", "trainer.default_root_dir", "trainer.enable_progress_bar",
    "callbacks.progress_bar", "callbacks.early_stopping", "callbacks.last_checkpoint", "logger",
    "run_dir",  # a key the configs of runs before 2026-12-25 carry (null, never read): resuming one is not a change
)  # fmt: skip
RUN_CONFIG = "run_config.yaml"


def model_class(cfg: DictConfig) -> type:
    return hydra.utils.get_class(cfg.model._target_)


def resolve_monitor(cfg: DictConfig) -> None:
    """Fill ``optimized_metric`` / ``optimized_mode`` from the model class when null."""
    metric, mode = model_class(cfg).monitor
    with open_dict(cfg):
        if cfg.get("optimized_metric") is None:
            cfg.optimized_metric = metric
        if cfg.get("optimized_mode") is None:
            cfg.optimized_mode = mode


def resolve_ckpt(cfg: DictConfig) -> str | None:
    """``ckpt_path``: null, ``last`` (this run folder's last checkpoint) or a path; checked against the saved run's config."""
    ckpt = cfg.get("ckpt_path")
    if ckpt is None:
        return None
    out = Path(cfg.paths.output_dir)
    path = out / "checkpoints" / "last.ckpt" if str(ckpt) == "last" else Path(str(ckpt))
    if not path.is_file():
        hint = "pass hydra.run.dir=<the earlier run folder> with ckpt_path=last" if str(ckpt) == "last" else "check the path"
        raise DataNotFoundError(f"ckpt_path={ckpt}: no checkpoint at {path}; {hint}")
    keys = _checkpoint_keys(path, ckpt)
    if "xview_model" not in keys:  # the mark every xview checkpoint carries (XviewModule.on_save_checkpoint; models.base.load_checkpoint reads it too)
        raise DataError(f"ckpt_path={ckpt}: {path} is not a train.py checkpoint (no xview_model in it); pass a run's checkpoints/last.ckpt (ckpt_path=last)")
    if "optimizer_states" not in keys:
        raise ConfigError(
            f"ckpt_path={ckpt}: {path} holds the model's weights only (the best epoch's checkpoint, callbacks.model_checkpoint.save_weights_only), "
            "not the optimiser's state a fit resumes from: resume from the run's checkpoints/last.ckpt (ckpt_path=last with hydra.run.dir=<the run>)"
        )
    saved = path.parent.parent / RUN_CONFIG
    if saved.exists():
        diff = [d for d in config_diff(_plain(OmegaConf.load(saved)), _plain(cfg), "") if not _runtime(d)]
        if diff:
            raise ConfigError(
                f"ckpt_path={ckpt}: the saved run {saved.parent} was made by a different config ({'; '.join(d.lstrip('.') for d in diff)}). "
                "Resume with the same config, or start a new run without ckpt_path"
            )
    return str(path)


def _checkpoint_keys(path: Path, given: Any) -> set[str]:
    """The top-level keys of a checkpoint, read without loading its tensors into memory (memory-mapped); ``given``: the ``ckpt_path`` value, for the message."""
    from xview.models.base import checkpoint_dict

    try:
        return set(checkpoint_dict(path))
    except Exception as e:  # a truncated or foreign file: say which
        hint = (
            "it may have been cut short: start a new run without ckpt_path"
            if path.name == "last.ckpt"
            else "pass a run's checkpoints/last.ckpt (ckpt_path=last)"
        )
        raise DataError(f"ckpt_path={given}: {path} is not a readable checkpoint ({type(e).__name__}: {e}); {hint}") from e


def _runtime(diff_line: str) -> bool:
    key = diff_line.split(":", 1)[0].lstrip(".")
    return any(key == k or key.startswith(k + ".") for k in RUNTIME_KEYS)


def _plain(cfg: Any) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg


def build(node: DictConfig, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate``; a user's mistake comes out as one clear error, not Hydra's wrapper.

    Our own checks (:class:`~xview.errors.UserError`) are re-raised as they are;
    a keyword the target does not take, or a value a library refuses (Lightning's
    Trainer, a torch optimiser), becomes a :class:`~xview.errors.ConfigError`
    naming the config node.
    """
    try:
        return hydra.utils.instantiate(node, **kwargs)
    except hydra.errors.InstantiationException as e:
        cause = e.__cause__
        if isinstance(cause, UserError):
            raise cause from None
        target = str(OmegaConf.select(node, "_target_") or "")
        if _is_config_mistake(cause, target):
            raise ConfigError(f"{_node_key(node)} ({target}): {cause}") from e
        raise


def _is_config_mistake(error: BaseException | None, target: str) -> bool:
    """A keyword the target does not take, or a value a library's constructor refuses (ours raise UserError)."""
    if isinstance(error, MisconfigurationException):
        return True
    if isinstance(error, ValueError) and not target.startswith("xview."):
        return True
    return isinstance(error, TypeError) and any(s in str(error) for s in ("unexpected keyword argument", "required positional argument", "got multiple values"))


def _node_key(node: DictConfig) -> str:
    key = node._get_full_key(None) if hasattr(node, "_get_full_key") else ""
    return key or "config"


def job_command() -> str:
    """``python train.py <this job's overrides>``, read from Hydra inside train.py's app (a sweep's job: its own values)."""
    from hydra.core.hydra_config import HydraConfig

    overrides = HydraConfig.get().overrides
    run_dir = [o for o in overrides.hydra if str(o).startswith("hydra.run.dir=")]  # where a resume must point
    return " ".join(["python train.py", *(shlex.quote(str(o)) for o in [*overrides.task, *run_dir])])


def _run_record(out: Path, command: str | None, resumed: bool, fit_wall_s: float | None, code: dict | None) -> dict[str, Any]:
    """The command, code and fit time metrics.json keeps: across a resume, the first sitting's command and code
    (:func:`~xview.provenance.code_version`, taken as the sitting started), each resume's, and the sittings' summed time."""
    earlier = {}
    if resumed and (out / "metrics.json").is_file():
        try:
            earlier = read_json(out / "metrics.json")
        except UserError:  # a corrupt record: start a new one rather than lose the fit
            earlier = {}
    if not resumed:
        return {"command": command, "code": code, "fit_wall_s": fit_wall_s, "fit_wall_complete": fit_wall_s is not None}
    known = earlier.get("fit_wall_s")
    commands = earlier.get("resume_commands", [])
    codes = earlier.get("resume_codes", [])
    return {
        "command": earlier.get("command") or command,
        "code": earlier.get("code") if earlier else code,  # None: a first sitting from before the code was recorded
        "resume_commands": [*commands, command],
        "resume_codes": [*codes, *[None] * (len(commands) - len(codes)), code],  # one a resume, as resume_commands
        "fit_wall_s": None if fit_wall_s is None else fit_wall_s + (known or 0.0),
        "fit_wall_complete": bool(earlier.get("fit_wall_complete")) and known is not None and fit_wall_s is not None,  # a sitting that crashed wrote no time
    }


def train(cfg: DictConfig, command: str | None = None) -> dict[str, Any]:
    """Fit and test one run; returns the metrics and the best checkpoint path (``command``: what made it, for metrics.json)."""
    code = code_version()  # as the sitting starts: a commit made during the fit is not what it ran
    resolve_monitor(cfg)
    ckpt_path = resolve_ckpt(cfg)
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    precision = trainer_precision(cfg)
    if precision != str(cfg.trainer.get("precision", "32-true")):
        with open_dict(cfg):
            cfg.trainer.precision = precision  # run_config.yaml and the checkpoints say what really ran
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / RUN_CONFIG).exists():
        atomic_write_bytes(out / RUN_CONFIG, OmegaConf.to_yaml(cfg, resolve=True).encode())

    cls = model_class(cfg)
    datamodule = build(cfg.data, mode=cls.pair_mode)
    model = build(cfg.model)
    callbacks = [build(c) for c in (cfg.get("callbacks") or {}).values() if c is not None and "_target_" in c]
    loggers = [build(c) for c in (cfg.get("logger") or {}).values() if c is not None and "_target_" in c]
    trainer: L.Trainer = build(cfg.trainer, callbacks=callbacks, logger=loggers or False)

    fit_wall_s = None
    if cfg.get("train", True):
        t0 = time.perf_counter()
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt_path)
        fit_wall_s = time.perf_counter() - t0
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    best = next((c.best_model_path for c in callbacks if isinstance(c, L.pytorch.callbacks.ModelCheckpoint) and c.monitor is not None), "") or None
    if cfg.get("test", True):
        use = best if best and not trainer.fast_dev_run else None
        if use is None and not trainer.fast_dev_run:
            log.warning("no best checkpoint: testing the current weights")
        trainer.test(model, datamodule=datamodule, ckpt_path=use)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items() if k.startswith("test/")})
    value = metrics.get(cfg.optimized_metric, float("nan"))
    result = {
        "metric": cfg.optimized_metric,
        "mode": cfg.optimized_mode,
        "value": value,
        "best_ckpt": best,
        "metrics": metrics,
        **_run_record(out, command, ckpt_path is not None, fit_wall_s, code),
    }
    write_json(out / "metrics.json", result)
    log.info("%s = %s; best checkpoint %s", cfg.optimized_metric, value, best)
    return result


def train_in_sweep(cfg: DictConfig) -> float:
    """``train`` for a Hydra app: a user error is one line (exit 2); in a multirun a failed job scores NaN and the sweep goes on."""
    result = run_task(lambda c: train(c, job_command()), cfg, cfg.paths.output_dir)
    return result if isinstance(result, float) else float(result["value"])
