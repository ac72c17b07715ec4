"""Training of the isolation classifiers: Adam on class-balanced cross-entropy, members of an
ensemble in parallel processes.

Examples
--------
>>> import numpy as np
>>> from workbench.diagnosis.classifiers import ClassifierConfig
>>> rng = np.random.default_rng(0)
>>> x = np.concatenate([rng.normal(-2, 1, (200, 2)), rng.normal(2, 1, (200, 2))])
>>> y = np.repeat([0, 1], 200)
>>> clf = train_classifier(x, y, ["a", "b"], ["none", "fault"], ClassifierConfig(kind="neural", epochs=5))
>>> float((clf.predict(x) == y).mean()) > 0.95
True
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Sequence

import numpy as np
import torch
from torch import Tensor, nn

from workbench.diagnosis.classifiers import Classifier, ClassifierConfig, Ensemble, build_model, case_rows
from workbench.diagnosis.classifiers import pad_sequences
from workbench.errors import ConfigError, DataError
from workbench.parallel import worker_init
from workbench.progress import ProgressCallback, report

__all__ = ["train_classifier"]


def train_classifier(x: np.ndarray, y: np.ndarray, features: Sequence[str], classes: Sequence[str],
                     config: ClassifierConfig | None = None, progress: ProgressCallback | None = None,
                     case_ids: np.ndarray | None = None, workers: int = 1) -> Classifier:
    """Fit a classifier on feature rows ``x`` (N, D) and class indices ``y`` (N,).

    The recurrent kind also needs ``case_ids`` (N,): the case of each row, each case's rows
    in time order (padding at a case's end cannot reach its earlier samples: the GRU is causal).
    An ensemble's members (``config.members``) are trained in up to ``workers`` processes
    of one torch thread each; member i is the model of seed ``config.seed + i`` wherever it
    is trained (up to the rounding of another thread count). ``progress(done, total)`` is
    called after each epoch of a single model, or after each member of an ensemble."""
    config = config or ClassifierConfig()
    x = np.array(x, dtype=np.float32)
    y = np.array(y, dtype=np.int64)
    if x.ndim != 2 or len(x) != len(y) or x.shape[1] != len(features):
        raise DataError(f"features must be (N, {len(features)}) with N labels, got {x.shape} and {y.shape}")
    if not np.all(np.isfinite(x)):
        raise DataError("features hold non-finite values")
    if config.kind == "recurrent" and case_ids is None:
        raise ValueError("the recurrent classifier needs case_ids: the case of each feature row")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    mean = torch.as_tensor(x.mean(0))
    std = torch.as_tensor(np.where(x.std(0) > 1e-9, x.std(0), 1.0).astype(np.float32))
    xs = ((torch.as_tensor(x) - mean) / std).numpy()
    counts = torch.bincount(torch.as_tensor(y), minlength=len(classes)).float()
    # square-root class balancing: rare faults count more without flooding "none" with alarms
    weights = torch.where(counts > 0, (counts.sum() / (len(classes) * counts.clamp(min=1))).sqrt(), torch.zeros_like(counts))
    groups = case_rows(case_ids, len(x)) if config.kind == "recurrent" else None
    jobs = [(replace(config, seed=config.seed + i), xs, y, groups, weights.numpy(), len(classes),
             progress if config.members == 1 else None) for i in range(config.members)]
    t0 = time.perf_counter()
    results = []
    if workers > 1 and config.members > 1:
        with ProcessPoolExecutor(max_workers=min(workers, config.members), initializer=worker_init) as pool:
            for result in pool.map(_train_member, *zip(*jobs)):
                results.append(result)
                report(progress, len(results), config.members)
    else:
        for job in jobs:
            results.append(_train_member(*job))
            if config.members > 1:
                report(progress, len(results), config.members)
    models = []
    for state, _, _ in results:
        m = build_model(config, x.shape[1], len(classes))
        m.load_state_dict(state)
        models.append(m)
    histories = [h for _, h, _ in results]
    info = {"loss_history": np.mean(histories, axis=0).tolist(), "wall_time_s": time.perf_counter() - t0,
            "n_samples": int(len(x)), "lr_final": results[0][2]}
    if config.members > 1:
        info["member_final_loss"] = [h[-1] for h in histories]
    model = models[0] if config.members == 1 else Ensemble(models)
    return Classifier(model.eval(), config, list(features), list(classes), mean, std, info, weights)


def _train_member(config: ClassifierConfig, xs: np.ndarray, y: np.ndarray, groups: list[np.ndarray] | None,
                  weights: np.ndarray, n_classes: int,
                  progress: ProgressCallback | None) -> tuple[dict, list[float], float]:
    """One model on standardised rows ``xs``, seeded by ``config.seed``: its state, loss per
    epoch and final learning rate."""
    torch.manual_seed(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    xt = torch.as_tensor(xs)
    yt = torch.as_tensor(y)
    centres = None
    if config.kind == "fuzzy":  # rules start on training samples, drawn per class
        idx = []
        present = [k for k in range(n_classes) if (y == k).any()]
        for r in range(config.n_rules):
            k = present[r % len(present)]
            pool = np.flatnonzero(y == k)
            idx.append(int(pool[torch.randint(len(pool), (1,), generator=gen)]))
        centres = xt[idx]
    model = build_model(config, xt.shape[1], n_classes, centres)
    w = torch.as_tensor(weights)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = (torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=config.epochs) if config.lr_schedule == "cosine"
                else None)
    if config.kind == "recurrent":
        history = _fit_sequences(model, opt, xt, yt, groups, w, config, gen, progress, schedule)
    else:
        history = _fit_rows(model, opt, xt, yt, w, config, gen, progress, schedule)
    return model.state_dict(), history, float(opt.param_groups[0]["lr"])


def _fit_rows(model: nn.Module, opt: torch.optim.Optimizer, xt: Tensor, yt: Tensor, weights: Tensor,
              config: ClassifierConfig, gen: torch.Generator, progress: ProgressCallback | None,
              schedule: torch.optim.lr_scheduler.LRScheduler | None = None) -> list[float]:
    """Epochs of shuffled row batches (fuzzy, neural); the class-weighted cross-entropy.
    ``schedule``, if given, is stepped once per epoch."""
    loss_fn = nn.CrossEntropyLoss(weight=weights)
    history = []
    for epoch in range(config.epochs):
        perm = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(xt), config.batch_size):
            b = perm[i : i + config.batch_size]
            opt.zero_grad()
            loss = loss_fn(model(xt[b]), yt[b])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(b)
        history.append(total / len(xt))
        if schedule is not None:
            schedule.step()
        report(progress, epoch + 1, config.epochs)
    return history


def _fit_sequences(model: nn.Module, opt: torch.optim.Optimizer, xt: Tensor, yt: Tensor, groups: list[np.ndarray],
                   weights: Tensor, config: ClassifierConfig, gen: torch.Generator,
                   progress: ProgressCallback | None,
                   schedule: torch.optim.lr_scheduler.LRScheduler | None = None) -> list[float]:
    """Epochs of whole-case batches for the recurrent classifier; the class-weighted mean
    cross-entropy over the real (unpadded) rows; gradients clipped to norm 1; ``schedule``,
    if given, stepped once per epoch."""
    seq, mask = pad_sequences([xt[g] for g in groups])
    labels, _ = pad_sequences([yt[g].unsqueeze(-1) for g in groups])
    labels = labels.squeeze(-1)
    history = []
    for epoch in range(config.epochs):
        perm = torch.randperm(len(groups), generator=gen)
        total, rows = 0.0, 0
        for i in range(0, len(groups), config.cases_per_batch):
            b = perm[i : i + config.cases_per_batch]
            m = mask[b].reshape(-1)
            scores = model(seq[b]).reshape(-1, weights.numel())[m]
            target = labels[b].reshape(-1)[m]
            opt.zero_grad()
            loss = nn.functional.cross_entropy(scores, target, weight=weights)
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            total += float(loss.detach()) * int(m.sum())
            rows += int(m.sum())
        history.append(total / rows)
        if schedule is not None:
            schedule.step()
        report(progress, epoch + 1, config.epochs)
    return history
