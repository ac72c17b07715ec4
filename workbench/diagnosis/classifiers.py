"""Fault-isolation classifiers on residual features, in torch.

* :class:`FuzzyClassifier` — a zero-order Takagi–Sugeno (ANFIS-style) model: R rules, each
  with a Gaussian membership function per feature (centre c, width σ); firing strength
  w_r(x) = Π_d exp(−½((x_d − c_rd)/σ_rd)²), normalised over the rules; the class scores are
  Σ_r w̄_r θ_r. Trained end to end by gradient descent (centres, widths, consequents), its
  rules print as "IF feature is about c (±σ) AND … THEN class".
* :class:`NeuralClassifier` — a two-hidden-layer perceptron on each sample's features.
* :class:`RecurrentClassifier` — a GRU over the feature rows of a case so far: it keeps what
  a fixed window forgets (the step in a reading at a fault's onset, how a residual has grown
  since), which tells apart faults whose present residuals look alike. Causal: the class at
  sample k depends on samples ≤ k only; it needs each row's case (``case_ids``).
* :class:`Ensemble` — ``members`` copies of one kind, trained alike from different seeds,
  whose log-probabilities are averaged (a deep ensemble: Lakshminarayanan et al., "Simple
  and scalable predictive uncertainty estimation using deep ensembles", NeurIPS 2017). The
  members disagree most where a single model's decision depends on its seed, and there
  the average is steadier than any of them.

Features are standardised with the training set's mean and standard deviation, stored with
the model. :func:`train_classifier` fits each with Adam on class-balanced cross-entropy, and
the decision divides the balancing out again (:class:`Classifier`); the members of an
ensemble can be trained in parallel processes. Checkpoints are one file, written
atomically and validated on load.

Examples
--------
>>> import torch
>>> model = NeuralClassifier(n_features=3, n_classes=2, hidden=4)
>>> model(torch.zeros(5, 3)).shape
torch.Size([5, 2])
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
import torch
from torch import Tensor, nn

from workbench._version import __version__
from workbench.errors import ConfigError, DataError
from workbench.validation import require_int, require_positive
from workbench.io.torchfile import load_payload, save_payload

FORMAT = "workbench-classifier"
#: The class the valve states report (:meth:`Classifier.predict`, ``loops_out``).
DISCONNECTION = "loop_disconnection"


class FuzzyClassifier(nn.Module):
    """Zero-order Takagi–Sugeno classifier with Gaussian memberships (see module docstring)."""

    def __init__(self, n_features: int, n_classes: int, n_rules: int = 24, centres: Tensor | None = None) -> None:
        super().__init__()
        self.centres = nn.Parameter(centres.clone() if centres is not None else torch.randn(n_rules, n_features))
        self.log_widths = nn.Parameter(torch.zeros(n_rules, n_features))
        self.consequents = nn.Parameter(torch.zeros(n_rules, n_classes))

    def firing(self, x: Tensor) -> Tensor:
        """Normalised firing strengths (B, R), computed in the log domain."""
        z = (x.unsqueeze(1) - self.centres) / self.log_widths.exp()
        return torch.softmax(-0.5 * (z * z).sum(-1), dim=-1)

    def forward(self, x: Tensor) -> Tensor:
        """Class scores (logits) of the feature rows ``x``."""
        return self.firing(x) @ self.consequents

    def rules(self, features: Sequence[str], classes: Sequence[str], mean: Tensor, std: Tensor, top: int = 3) -> list[str]:
        """The rules in words: for each, the ``top`` most selective features (narrowest σ), in physical units."""
        lines = []
        widths = self.log_widths.detach().exp()
        for r in range(self.centres.shape[0]):
            order = torch.argsort(widths[r])[:top]
            parts = []
            for d in order.tolist():
                c = float(self.centres[r, d].detach() * std[d] + mean[d])
                s = float(widths[r, d] * std[d])
                parts.append(f"{features[d]} is about {c:.3g} (±{s:.2g})")
            probs = torch.softmax(self.consequents[r].detach(), dim=0)
            k = int(torch.argmax(probs))
            lines.append(f"rule {r + 1}: IF " + " AND ".join(parts) + f" THEN {classes[k]} ({float(probs[k]):.2f})")
        return lines


class NeuralClassifier(nn.Module):
    """Multilayer perceptron: features → hidden → hidden → class scores."""

    def __init__(self, n_features: int, n_classes: int, hidden: int = 64) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_features, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, n_classes))

    def forward(self, x: Tensor) -> Tensor:
        """Class scores (logits) of the feature rows ``x``."""
        return self.net(x)


class RecurrentClassifier(nn.Module):
    """Encoder (linear + ReLU) → GRU over the samples of a case → class scores from the
    encoding and the GRU state (see module docstring). ``forward`` takes (B, T, D) feature
    sequences and returns (B, T, K) scores."""

    def __init__(self, n_features: int, n_classes: int, hidden: int = 64) -> None:
        super().__init__()
        self.encoder = nn.Sequential(nn.Linear(n_features, hidden), nn.ReLU())
        self.gru = nn.GRU(hidden, hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_classes))

    def forward(self, x: Tensor) -> Tensor:
        """Class scores (logits) of the feature rows ``x``."""
        z = self.encoder(x)
        g, _ = self.gru(z)
        return self.head(torch.cat([z, g], dim=-1))


class Ensemble(nn.Module):
    """Members of one kind; ``forward`` returns the mean of their log-softmax scores, (B, K) or
    (B, T, K) as the members' (see module docstring)."""

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, x: Tensor) -> Tensor:
        """Class scores (logits) of the feature rows ``x``."""
        return torch.stack([torch.log_softmax(m(x), dim=-1) for m in self.members]).mean(0)


def _is_recurrent(model: nn.Module) -> bool:
    return isinstance(model, RecurrentClassifier) or (isinstance(model, Ensemble)
                                                      and isinstance(model.members[0], RecurrentClassifier))


KINDS = ("fuzzy", "neural", "recurrent")
LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class ClassifierConfig:
    """Attributes
    ----------
    kind : {'fuzzy', 'neural', 'recurrent'}
    n_rules : int, rules of the fuzzy model.
    hidden : int, width of the neural and recurrent models.
    epochs : int, passes over the training set.
    batch_size : int, rows per step (fuzzy, neural).
    cases_per_batch : int, whole cases per step (recurrent).
    lr : float, Adam's learning rate (at the start, with a schedule).
    lr_schedule : {'constant', 'cosine'}
        'cosine' anneals the learning rate from ``lr`` to 0 over the epochs (Loshchilov and
        Hutter, "SGDR", ICLR 2017, without restarts).
    seed : int
        Seed of the (first) model; member i of an ensemble has ``seed + i``.
    members : int
        Models of the ensemble (:class:`Ensemble`); 1: a single model.
    """

    kind: str = "neural"
    n_rules: int = 24
    hidden: int = 64
    epochs: int = 40
    batch_size: int = 512
    cases_per_batch: int = 32
    lr: float = 3e-3
    lr_schedule: str = "constant"
    seed: int = 0
    members: int = 1

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"ClassifierConfig.kind must be one of {KINDS}, got {self.kind!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"ClassifierConfig.lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        require_positive(self, "lr")
        require_int(self, "n_rules", "hidden", "epochs", "batch_size", "cases_per_batch", "members")
        require_int(self, "seed", minimum=0)


@dataclass
class Classifier:
    """A trained classifier with its feature scaling, names and classes.

    ``class_weights`` (K,) are the weights of its training loss. The weighted loss makes the
    model's scores those of a posterior tilted by w_k; :meth:`predict` takes the class of
    highest score − log w_k, which divides the tilt out again (logit adjustment, Menon et
    al., "Long-tail learning via logit adjustment", ICLR 2021): the weights help the rare
    faults be learnt without tilting the decision towards them. None: no adjustment.
    """

    model: nn.Module
    config: ClassifierConfig
    features: list[str]
    classes: list[str]
    mean: Tensor
    std: Tensor
    info: dict
    class_weights: Tensor | None = None

    def _decide(self, scores: Tensor, loops_out: Tensor | None = None) -> Tensor:
        if self.class_weights is not None:
            w = self.class_weights.to(scores.dtype)
            # a class absent from training (weight 0) is left as it is
            scores = scores - torch.where(w > 0, w.clamp(min=1e-30).log(), torch.zeros_like(w))
        if loops_out is not None and DISCONNECTION in self.classes:
            # the valve states say whether loops are out: a loop disconnection where they
            # are, never where they are not
            k = self.classes.index(DISCONNECTION)
            scores = scores.clone()
            scores[..., k] = torch.where(loops_out, torch.inf, -torch.inf)
        return scores.argmax(-1)

    @torch.no_grad()
    def predict(self, x: np.ndarray, case_ids: np.ndarray | None = None,
                loops_out: np.ndarray | None = None) -> np.ndarray:
        """Class indices for feature rows (N, D).

        ``case_ids`` (N,) names each row's case; the recurrent classifier needs it and reads
        each case's rows in the order given (time order, as in a fault set's table). The
        others classify every row on its own and ignore it.

        ``loops_out`` (N,) of bool, where given, is the control room's valve states: True
        where fewer loops are open than the field has. A disconnection the valve states
        report is no question for the residuals: those rows are a loop disconnection, and
        the others are never one (their next most likely class is taken). None: the class
        is decided from the features alone, as for a disconnection the valve states do not
        report.
        """
        xt = (torch.as_tensor(np.asarray(x, dtype=np.float32)) - self.mean) / self.std
        out_t = None
        if loops_out is not None:
            out_t = torch.as_tensor(np.asarray(loops_out, dtype=bool))
            if out_t.shape != (len(xt),):
                raise ValueError(f"loops_out must hold one bool per feature row ({len(xt)}), got shape "
                                 f"{tuple(out_t.shape)}")
        if not _is_recurrent(self.model):
            return self._decide(self.model(xt), out_t).numpy()
        if case_ids is None:
            raise ValueError("the recurrent classifier needs case_ids: the case of each feature row")
        groups = case_rows(case_ids, len(xt))
        out = np.empty(len(xt), dtype=np.int64)
        for i in range(0, len(groups), 64):
            chunk = groups[i : i + 64]
            seq, _ = pad_sequences([xt[g] for g in chunk])
            valves = None
            if out_t is not None:
                valves = torch.zeros(seq.shape[:2], dtype=torch.bool)
                for j, g in enumerate(chunk):
                    valves[j, : len(g)] = out_t[g]
            pred = self._decide(self.model(seq), valves)
            for j, g in enumerate(chunk):
                out[g] = pred[j, : len(g)].numpy()
        return out

    def rules(self, top: int = 3) -> list[str]:
        """The fuzzy classifier's rules in words (an ensemble's prefixed by their member)."""
        if self.config.kind != "fuzzy":
            raise ValueError("only the fuzzy classifier has rules")
        if not isinstance(self.model, Ensemble):
            return self.model.rules(self.features, self.classes, self.mean, self.std, top)
        return [f"member {i + 1}, {line}" for i, m in enumerate(self.model.members)
                for line in m.rules(self.features, self.classes, self.mean, self.std, top)]


def build_model(config: ClassifierConfig, n_features: int, n_classes: int, centres: Tensor | None = None) -> nn.Module:
    """One model of ``config.kind`` (``config.members`` ignored)."""
    if config.kind == "fuzzy":
        return FuzzyClassifier(n_features, n_classes, config.n_rules, centres)
    if config.kind == "recurrent":
        return RecurrentClassifier(n_features, n_classes, config.hidden)
    return NeuralClassifier(n_features, n_classes, config.hidden)


def case_rows(case_ids: np.ndarray, n: int) -> list[np.ndarray]:
    """Row indices of each case, rows in the order given."""
    ids = np.asarray(case_ids)
    if ids.shape != (n,):
        raise ValueError(f"case_ids must hold one case per feature row ({n}), got shape {ids.shape}")
    return list(pd.Series(np.arange(n)).groupby(ids, sort=False).indices.values())


def pad_sequences(seqs: Sequence[Tensor]) -> tuple[Tensor, Tensor]:
    """Sequences (T_i, D) → zero-padded (B, T_max, D) and a (B, T_max) mask of real rows."""
    t_max = max(len(s) for s in seqs)
    out = torch.zeros(len(seqs), t_max, seqs[0].shape[-1], dtype=seqs[0].dtype)
    mask = torch.zeros(len(seqs), t_max, dtype=torch.bool)
    for i, s in enumerate(seqs):
        out[i, : len(s)] = s
        mask[i, : len(s)] = True
    return out, mask


def save_classifier(clf: Classifier, path: str | Path) -> Path:
    """Write a classifier checkpoint atomically; returns its path."""
    payload = {
        "format": FORMAT, "workbench_version": __version__, "config": asdict(clf.config),
        "features": clf.features, "classes": clf.classes, "mean": clf.mean, "std": clf.std,
        "state_dict": clf.model.state_dict(), "info": clf.info, "class_weights": clf.class_weights,
    }
    return save_payload(payload, path)


def load_classifier(path: str | Path) -> Classifier:
    """Read and validate a classifier checkpoint (clear errors for a wrong or corrupt file)."""
    payload = load_payload(path, FORMAT, "classifier")
    try:
        config = ClassifierConfig(**payload["config"])
        models = [build_model(config, len(payload["features"]), len(payload["classes"])) for _ in range(config.members)]
        model = models[0] if config.members == 1 else Ensemble(models)
        model.load_state_dict(payload["state_dict"])
        weights = payload.get("class_weights")
        if weights is not None and tuple(weights.shape) != (len(payload["classes"]),):
            raise ValueError(f"class_weights of shape {tuple(weights.shape)} for {len(payload['classes'])} classes")
    except (KeyError, TypeError, RuntimeError, ValueError, AttributeError) as exc:
        raise DataError(f"{path}: classifier does not match its configuration ({exc})") from exc
    return Classifier(model.eval(), config, list(payload["features"]), list(payload["classes"]),
                      payload["mean"], payload["std"], dict(payload.get("info", {})), weights)


__all__ = ["FORMAT", "DISCONNECTION", "KINDS", "LR_SCHEDULES", "FuzzyClassifier", "NeuralClassifier",
           "RecurrentClassifier", "Ensemble", "ClassifierConfig", "Classifier", "build_model", "case_rows",
           "pad_sequences", "save_classifier", "load_classifier"]
