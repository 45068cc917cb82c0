"""Training the MC-dropout completion network: seeded, checkpointed, resumable (torch).

``tactile-glances prior train --config docs/prior.toml`` runs :func:`train`.
Everything that decides a step is derived from (seed, step): the batch (a
seeded permutation per epoch), the flips and the dropout masks, so a run
stopped at any checkpoint and resumed gives the same weights as one that never
stopped (same thread count). A checkpoint (model, optimiser state, step,
training seconds so far, the loss history) is written atomically every
``checkpoint_minutes`` and at the end of each invocation; an invocation stops
after ``max_minutes`` or at ``steps``.

Loss (per example, over the view's **hidden** voxels only: the seen ones are
imposed on every hypothesis anyway): for each of ``draws`` dropout-mask draws
k, L_k = BCE + (1 - soft Jaccard); the example's loss is
``(1 - mix) * min_k L_k + mix * mean_k L_k``. The min (best of K) lets different
masks complete the shape differently instead of all regressing to the mean
(which is what makes plain MC-dropout samples agree too much); the mean keeps
every draw plausible.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from core.errors import ConfigError, Terminated
from core.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from core.prior.data import PairSet
from core.prior.network import CompletionNet, draw_masks, parameter_count
from core.prior.settings import NetConfig, TrainConfig
from core.signals import handling

CHECKPOINT = "checkpoint.pt"
#: the [train] settings a resumed run must share with its checkpoint (they decide every step)
SCHEDULE_KEYS = ("seed", "steps", "batch", "draws", "mix", "lr", "warmup", "weight_decay")
LOSSES = "losses.csv"
TRAINING_JSON = "training.json"


@dataclass
class TrainState:
    """What an invocation ends with."""

    step: int
    seconds: float
    history: list[dict] = field(default_factory=list)
    finished: bool = False


def hidden_loss(logits: torch.Tensor, truth: torch.Tensor, hidden: torch.Tensor) -> torch.Tensor:
    """BCE + (1 - soft Jaccard) per example over ``hidden`` voxels; shapes (B, R, R, R) -> (B,)."""
    dims = (1, 2, 3)
    count = hidden.sum(dims).clamp_min(1.0)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, truth, reduction="none")
    bce = (bce * hidden).sum(dims) / count
    p = torch.sigmoid(logits) * hidden
    t = truth * hidden
    inter = (p * t).sum(dims)
    union = (p + t - p * t).sum(dims)
    return bce + 1.0 - (inter + 1.0) / (union + 1.0)


def best_of_k_loss(
    net: CompletionNet,
    inputs: torch.Tensor,
    truth: torch.Tensor,
    draws: int,
    mix: float,
    generator: torch.Generator,
) -> torch.Tensor:
    """The batch's mean best-of-K loss (see the module doc)."""
    b = inputs.shape[0]
    z, e2, e1 = net.encode(inputs)
    rep = lambda t: t.repeat_interleave(draws, 0)  # noqa: E731 - example-major order
    logits = net.decode(rep(z), rep(e2), rep(e1), draw_masks(net.cfg, b * draws, generator))
    hidden = 1.0 - inputs[:, 0] - inputs[:, 1]
    per = hidden_loss(logits, rep(truth), rep(hidden)).view(b, draws)
    return ((1.0 - mix) * per.min(1).values + mix * per.mean(1)).mean()


def _batch_rows(n: int, batch: int, seed: int, step: int) -> np.ndarray:
    """Rows of step ``step``: a seeded permutation per epoch, in consecutive slices."""
    per_epoch = max(n // batch, 1)
    epoch, slot = divmod(step, per_epoch)
    order = np.random.default_rng([seed, epoch]).permutation(n)
    return order[slot * batch : (slot + 1) * batch]


def _lr(cfg: TrainConfig, step: int) -> float:
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    t = min((step - cfg.warmup) / max(cfg.steps - cfg.warmup, 1), 1.0)
    low = cfg.lr / 20
    return low + 0.5 * (cfg.lr - low) * (1 + math.cos(math.pi * t))


def _save(
    folder: Path,
    net: CompletionNet,
    opt: torch.optim.Optimizer,
    state: TrainState,
    net_cfg: NetConfig,
    cfg: TrainConfig,
    meta: dict,
) -> None:
    moments = opt.state_dict()
    buf = io.BytesIO()
    torch.save(
        {
            "model": net.state_dict(),
            "optimizer": moments,
            "step": state.step,
            "seconds": state.seconds,
            "net": net_cfg.to_dict(),
            "train": asdict(cfg),
            "meta": meta,
        },
        buf,
    )
    atomic_write_bytes(folder / CHECKPOINT, buf.getvalue())
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=["step", "seconds", "train_loss", "val_loss", "lr"])
    w.writeheader()
    w.writerows(state.history)
    atomic_write_text(folder / LOSSES, out.getvalue())
    atomic_write_json(
        folder / TRAINING_JSON,
        {
            "step": state.step,
            "seconds": state.seconds,
            "net": net_cfg.to_dict(),
            "train": asdict(cfg),
            "parameters": parameter_count(net),
            **meta,
        },
    )


def load_checkpoint(folder: Path) -> dict | None:
    path = folder / CHECKPOINT
    if not path.is_file():
        return None
    return torch.load(path, map_location="cpu", weights_only=False)


def validation_loss(net: CompletionNet, val: PairSet, cfg: TrainConfig) -> float:
    """Mean best-of-K loss on the fixed validation examples with fixed masks (seed 12345)."""
    rows = np.arange(min(cfg.val_examples, len(val)))
    if len(rows) == 0:
        return float("nan")
    gen = torch.Generator().manual_seed(12345)
    total = 0.0
    net.eval()
    with torch.no_grad():
        for s in range(0, len(rows), 16):
            x, t = val.unpack(rows[s : s + 16])
            loss = best_of_k_loss(
                net, torch.from_numpy(x), torch.from_numpy(t), cfg.draws, cfg.mix, gen
            )
            total += float(loss) * len(x)
    net.train()
    return total / len(rows)


@contextlib.contextmanager
def _stop_between_steps() -> Iterator[list[BaseException]]:
    """While training runs, Ctrl-C and SIGTERM are noted in the list the block gets, not
    raised in the middle of a step (an optimiser half-way through its update would be saved
    as the weights); the loop saves its checkpoint after the step and raises the first one
    (``KeyboardInterrupt`` or :class:`~core.errors.Terminated`). A second signal raises at
    once. Only in the main thread; the handlers before are restored afterwards."""
    asked: list[BaseException] = []

    def note(signum: int, frame: object) -> None:
        if asked:
            raise asked[0]
        asked.append(Terminated() if signum == signal.SIGTERM else KeyboardInterrupt())

    with handling({signal.SIGINT: note, signal.SIGTERM: note}):
        yield asked


def check_training_folder(folder: Path) -> None:
    """Refuse a ``folder`` that is a file or holds files but none of a training's
    (a run's or a sweep's folder, say), so training never writes among them."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{folder}: a file, expected a training folder")
    if not folder.is_dir():
        return
    names = {p.name for p in folder.iterdir()}
    if names and not names & {CHECKPOINT, LOSSES, TRAINING_JSON}:
        raise ConfigError(
            f"{folder}: holds files but no training ({CHECKPOINT}); "
            "choose a new or empty folder (--out DIR)"
        )


def train(
    pairs: PairSet | Callable[[], PairSet],
    folder: str | Path,
    net_cfg: NetConfig,
    cfg: TrainConfig,
    meta: dict | None = None,
    progress: Callable[[str], None] | None = None,
    stop_at: int | None = None,
) -> TrainState:
    """Train (or resume training) in ``folder``; returns where it stopped.

    ``stop_at`` ends this invocation at that step (the schedule still runs to ``cfg.steps``).

    ``meta`` (data hash, split, commit) is stored with every checkpoint. A
    checkpoint of another architecture or training config in ``folder`` is an error.
    ``pairs`` may be a function that reads them: it is called only when a step is to run.
    An invocation that runs no step (the training is done, or ``stop_at`` is reached)
    writes nothing, so a finished training's files, and the commit they name, stay as
    they were.
    """
    say = progress or (lambda _m: None)
    folder = Path(folder)
    check_training_folder(folder)
    folder.mkdir(parents=True, exist_ok=True)
    meta = dict(meta or {})
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(cfg.seed)
    net = CompletionNet(net_cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    state = TrainState(0, 0.0)
    ckpt = load_checkpoint(folder)
    if ckpt is not None:
        if ckpt["net"] != net_cfg.to_dict():
            raise ConfigError(f"{folder / CHECKPOINT}: trained with another [net] ({ckpt['net']})")
        was = {k: ckpt["train"].get(k) for k in SCHEDULE_KEYS}
        now_cfg = {k: getattr(cfg, k) for k in SCHEDULE_KEYS}
        if was != now_cfg:
            diff = sorted(k for k in SCHEDULE_KEYS if was[k] != now_cfg[k])
            raise ConfigError(
                f"{folder / CHECKPOINT}: trained with another [train] {', '.join(diff)}; "
                "resume with the same settings or choose another training folder"
            )
        had, has = ckpt["meta"].get("data_hash"), meta.get("data_hash")
        if had and has and had != has:
            raise ConfigError(
                f"{folder / CHECKPOINT}: trained on data {had}, this data set is {has}; "
                "resume on the same data or choose another training folder"
            )
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        state = TrainState(
            int(ckpt["step"]), float(ckpt["seconds"]), list(ckpt["meta"].get("history", []))
        )
        say(f"resumed at step {state.step} ({state.seconds / 60:.1f} training minutes so far)")
    last = cfg.steps if stop_at is None else min(int(stop_at), cfg.steps)
    if state.step >= last:  # nothing to run: the pairs are not read, and nothing is written
        state.finished = state.step >= cfg.steps
        return state
    pairs = pairs() if callable(pairs) else pairs
    train_set, val_set = pairs.select("train"), pairs.select("val")
    if len(train_set) == 0:
        raise ConfigError("the data set holds no training pairs")
    start = time.perf_counter()
    last_save = start
    net.train()
    running: list[float] = []
    with _stop_between_steps() as asked:
        while state.step < last:
            t_step = time.perf_counter()
            rows = _batch_rows(len(train_set), cfg.batch, cfg.seed, state.step)
            x, t = train_set.unpack(rows)
            flip = np.random.default_rng([cfg.seed, state.step, 1]).random(len(rows)) < 0.5
            x[flip] = x[flip][:, :, ::-1]  # mirror along the grid's x (the camera looks along +y)
            t[flip] = t[flip][:, ::-1]
            gen = torch.Generator().manual_seed(int(cfg.seed) * 1_000_003 + state.step)
            for g in opt.param_groups:
                g["lr"] = _lr(cfg, state.step)
            loss = best_of_k_loss(
                net,
                torch.from_numpy(np.ascontiguousarray(x)),
                torch.from_numpy(np.ascontiguousarray(t)),
                cfg.draws,
                cfg.mix,
                gen,
            )
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            state.step += 1
            state.seconds += time.perf_counter() - t_step
            running.append(float(loss.detach()))
            if state.step % cfg.eval_every == 0 or state.step == cfg.steps:
                val = validation_loss(net, val_set, cfg)
                row = {
                    "step": state.step,
                    "seconds": round(state.seconds, 1),
                    "train_loss": round(float(np.mean(running)), 5),
                    "val_loss": round(val, 5),
                    "lr": round(_lr(cfg, state.step - 1), 6),
                }
                state.history.append(row)
                running = []
                say(
                    f"step {row['step']}: train {row['train_loss']:.4f} val {row['val_loss']:.4f} "
                    f"({state.seconds / 60:.1f} min)"
                )
            now = time.perf_counter()
            out_of_time = now - start > 60 * cfg.max_minutes
            due = now - last_save > 60 * cfg.checkpoint_minutes or out_of_time or state.step == last
            if due or asked:  # a Ctrl-C or SIGTERM during the step: saved at its end
                _save(folder, net, opt, state, net_cfg, cfg, {**meta, "history": state.history})
                last_save = now
            if asked:
                say(f"stopped at step {state.step}: checkpoint saved; the same command resumes")
                raise asked[0]
            if out_of_time:
                break
    state.finished = state.step >= cfg.steps
    _save(folder, net, opt, state, net_cfg, cfg, {**meta, "history": state.history})
    return state
