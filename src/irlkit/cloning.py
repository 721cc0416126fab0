"""Behaviour cloning: an MLP classifier from Gymnasium observations to actions, run in numpy.

Inputs are Gymnasium observations (what demonstrations store; for Acrobot that is
``cos/sin`` of both angles and the two velocities, so angles never jump at ``+-pi``), standardised
with the training mean and standard deviation. Training uses scikit-learn's ``MLPClassifier``;
afterwards the weights are exported to a pure-numpy forward pass (no dropout or other randomness),
which reproduces ``MLPClassifier.predict`` exactly. Saved as ``weights.npz`` (no pickle) plus
``config.json`` in one folder, written atomically.

The demonstrations it learns from, :func:`expert_trajectories` and :func:`trajectory_arrays`,
live in :mod:`irlkit.data.synthetic` and are importable from here too.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import expit

from irlkit._io import atomic_dir, read_npz, write_json
from irlkit.data.synthetic import expert_trajectories, trajectory_arrays
from irlkit.envs.base import BatchedEnv, FloatArray, IntArray

__all__ = [
    "POLICY_MAX_BYTES",
    "ClonedPolicy",
    "expert_trajectories",
    "mlp_forward",
    "trajectory_arrays",
]

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "weights.npz"
FORMAT = "irlkit.cloned-policy/1"
_ACTIVATIONS = ("relu", "tanh", "logistic", "identity")


def _hidden(z: FloatArray, activation: str) -> FloatArray:
    if activation == "relu":
        return np.maximum(z, 0.0, out=z)
    if activation == "tanh":
        return np.tanh(z, out=z)
    if activation == "logistic":
        return expit(z, out=z)
    return z


def mlp_forward(
    x: FloatArray,
    coefs: Sequence[FloatArray],
    intercepts: Sequence[FloatArray],
    activation: str = "relu",
) -> FloatArray:
    """Output-layer scores of an MLP, in ``MLPClassifier``'s arithmetic order.

    Args:
        x: ``(B, n_in)`` (already standardised) inputs.
        coefs: weight matrices, ``coefs[i]`` of shape ``(n_i, n_{i+1})``.
        intercepts: biases, ``intercepts[i]`` of shape ``(n_{i+1},)``.
        activation: hidden activation (``relu``, ``tanh``, ``logistic``, ``identity``).

    Returns:
        ``(B, n_out)`` pre-activation scores of the output layer.
    """
    z = np.asarray(x, dtype=np.float64)
    for i, (W, b) in enumerate(zip(coefs, intercepts, strict=True)):
        z = z @ W
        z += b
        if i < len(coefs) - 1:
            z = _hidden(z, activation)
    return z


def _decide(scores: FloatArray, classes: IntArray) -> IntArray:
    """Classes from output scores: argmax (softmax output) or ``logistic > 0.5`` (two classes)."""
    if scores.shape[1] == 1:  # binary: MLPClassifier's logistic output thresholded at 0.5
        p = expit(scores[:, 0])
        return classes[(p > 0.5).astype(np.int64)]
    # Softmax is monotone, but MLPClassifier takes the argmax of the normalised probabilities;
    # computing them the same way keeps ties (and rounding) identical.
    tmp = scores - scores.max(axis=1, keepdims=True)
    e = np.exp(tmp)
    e /= e.sum(axis=1, keepdims=True)
    return classes[np.argmax(e, axis=1)]


@functools.cache
def _blas_controller() -> Any:
    """One threadpoolctl controller for the process (creating one inspects every library)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


class ClonedPolicy:
    """A behaviour-cloned policy (scikit-learn style: ``__init__`` stores, ``fit`` returns self).

    Args:
        hidden_layer_sizes: widths of the hidden layers.
        activation: hidden activation of ``MLPClassifier``.
        test_fraction: share of the samples held out to measure accuracy (split by sample).
        max_iter: ``MLPClassifier`` epochs.
        alpha: L2 penalty of ``MLPClassifier``.
        seed: seeds the split and the network's initialisation.

    Learned attributes: ``mean_``/``scale_`` ``(n_in,)`` standardisation, ``coefs_``,
    ``intercepts_``, ``classes_`` ``(K,)``, ``train_accuracy_``, ``test_accuracy_``,
    ``n_samples_``. After ``fit`` (or :meth:`load`), :meth:`predict` maps observations to actions
    with the pure-numpy forward pass; ``as_policy(env)`` wraps it for internal states.
    """

    deterministic = True

    def __init__(
        self,
        hidden_layer_sizes: Sequence[int] = (64, 64),
        *,
        activation: str = "relu",
        test_fraction: float = 0.2,
        max_iter: int = 500,
        alpha: float = 1e-4,
        seed: int = 0,
    ) -> None:
        self.hidden_layer_sizes = tuple(hidden_layer_sizes)
        self.activation = activation
        self.test_fraction = test_fraction
        self.max_iter = max_iter
        self.alpha = alpha
        self.seed = seed

    def _sklearn(self) -> Any:
        try:
            from sklearn.neural_network import MLPClassifier
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError(
                "behaviour cloning needs scikit-learn: pip install scikit-learn"
            ) from exc
        return MLPClassifier(
            hidden_layer_sizes=self.hidden_layer_sizes,
            activation=self.activation,
            alpha=self.alpha,
            max_iter=self.max_iter,
            random_state=self.seed,
        )

    def fit(self, observations: FloatArray, actions: IntArray) -> ClonedPolicy:
        """Train on ``observations`` ``(M, n_in)`` and integer ``actions`` ``(M,)``."""
        X = np.asarray(observations, dtype=np.float64)
        y = np.asarray(actions)
        if X.ndim != 2:
            raise ValueError(f"observations must have shape (M, n_in); got {X.shape}")
        if y.shape != (X.shape[0],):
            raise ValueError(f"actions must have shape ({X.shape[0]},); got {y.shape}")
        if not np.issubdtype(y.dtype, np.integer):
            raise ValueError(f"actions must be integers; got dtype {y.dtype}")
        if not np.all(np.isfinite(X)):
            raise ValueError("observations contain NaN or infinite values")
        if self.activation not in _ACTIVATIONS:
            raise ValueError(f"activation must be one of {_ACTIVATIONS}; got {self.activation!r}")
        if not 0.0 <= self.test_fraction < 1.0:
            raise ValueError(f"test_fraction must be in [0, 1); got {self.test_fraction}")
        if np.unique(y).size < 2:
            raise ValueError("actions hold a single class; cloning needs at least two")
        rng = np.random.default_rng(self.seed)
        order = rng.permutation(X.shape[0])
        n_test = round(self.test_fraction * X.shape[0])
        test, train = order[:n_test], order[n_test:]
        mean = X[train].mean(axis=0)
        scale = X[train].std(axis=0)
        scale[scale == 0] = 1.0
        clf = self._sklearn()
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from threadpoolctl import threadpool_limits

        # The network's matrices are tiny: a multi-threaded BLAS spends its time synchronising
        # rather than computing, so train on one thread.
        with warnings.catch_warnings(), threadpool_limits(limits=1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            clf.fit((X[train] - mean) / scale, y[train])
        self.mean_ = mean
        self.scale_ = scale
        self.coefs_ = [np.asarray(c, dtype=np.float64) for c in clf.coefs_]
        self.intercepts_ = [np.asarray(b, dtype=np.float64) for b in clf.intercepts_]
        self.classes_ = np.asarray(clf.classes_, dtype=np.int64)
        self.n_samples_ = int(X.shape[0])
        self.train_accuracy_ = float(np.mean(self.predict(X[train]) == y[train]))
        self.test_accuracy_ = (
            float(np.mean(self.predict(X[test]) == y[test])) if n_test else float("nan")
        )
        self.estimator_ = clf
        self.metadata_: dict[str, Any] = {}
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "coefs_"):
            raise ValueError("ClonedPolicy is not fitted: call fit(...) or ClonedPolicy.load(path)")

    def standardise(self, observations: FloatArray) -> FloatArray:
        """``(B, n_in)`` inputs as the network sees them."""
        self._check_fitted()
        X = np.asarray(observations, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.mean_.shape[0]:
            raise ValueError(
                f"observations must have shape (B, {self.mean_.shape[0]}); got {X.shape}"
            )
        out: FloatArray = (X - self.mean_) / self.scale_
        return out

    def predict(self, observations: FloatArray) -> IntArray:
        """``(B,)`` int64 actions for Gymnasium observations ``(B, n_in)``; deterministic.

        The forward pass runs with a single BLAS thread: its matrices are small, and a
        multi-threaded BLAS spends more time synchronising than computing on them (it is called
        once per step of every rollout).
        """
        with _blas_controller().limit(limits=1, user_api="blas"):
            return self._predict(observations)

    def _predict(self, observations: FloatArray) -> IntArray:
        scores = mlp_forward(
            self.standardise(observations), self.coefs_, self.intercepts_, self.activation
        )
        return _decide(scores, self.classes_)

    def as_policy(self, env: BatchedEnv) -> _StatePolicy:
        """A batched policy on ``env``'s internal states (converted to observations first)."""
        self._check_fitted()
        return _StatePolicy(self, env)

    # ----------------------------------------------------------------- persistence
    def save(self, path: str | Path, *, overwrite: bool = False, **metadata: Any) -> Path:
        """Write folder ``path`` with ``config.json`` and ``weights.npz``, atomically."""
        self._check_fitted()
        arrays: dict[str, FloatArray | IntArray] = {
            "mean": self.mean_,
            "scale": self.scale_,
            "classes": self.classes_,
        }
        for i, (W, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            arrays[f"coef_{i}"] = W
            arrays[f"intercept_{i}"] = b
        config = {
            "format": FORMAT,
            "activation": self.activation,
            "hidden_layer_sizes": list(self.hidden_layer_sizes),
            "n_layers": len(self.coefs_),
            "n_inputs": int(self.mean_.shape[0]),
            "classes": self.classes_.tolist(),
            "alpha": self.alpha,
            "max_iter": self.max_iter,
            "seed": self.seed,
            "test_fraction": self.test_fraction,
            "n_samples": self.n_samples_,
            "train_accuracy": self.train_accuracy_,
            "test_accuracy": self.test_accuracy_,
            "metadata": metadata,
        }
        with atomic_dir(path, overwrite=overwrite) as tmp:
            np.savez(tmp / WEIGHTS_FILE, allow_pickle=False, **arrays)
            write_json(tmp / CONFIG_FILE, config)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> ClonedPolicy:
        """Read a folder written by :meth:`save`; ``ValueError`` naming the file and field.

        Everything is checked against the weights actually present before anything is built:
        ``n_layers`` must be a positive integer no larger than the ``coef_*`` arrays in
        ``weights.npz``, the layer widths must match those arrays, ``scale`` must be finite and
        nonzero, ``classes`` at least two distinct integers; ``weights.npz`` is read within
        :data:`POLICY_MAX_BYTES` and without pickle. Any other problem is a ``ValueError`` too.
        """
        path = Path(path)
        cfg_path, w_path = path / CONFIG_FILE, path / WEIGHTS_FILE
        for p in (cfg_path, w_path):
            if not p.is_file():
                raise ValueError(
                    f"{p}: missing (a cloned policy is a folder with {CONFIG_FILE} "
                    f"and {WEIGHTS_FILE})"
                )
        cfg = _read_config(cfg_path)
        arrays = read_npz(w_path, max_bytes=POLICY_MAX_BYTES)
        n_coefs = sum(1 for k in arrays if k.startswith("coef_"))
        n_layers = _config_int(cfg, "n_layers", cfg_path, lo=1, hi=2**62)
        if n_layers > n_coefs:  # checked against the weights present, before any list is built
            first = next(i for i in range(n_coefs + 1) if f"coef_{i}" not in arrays)
            raise ValueError(
                f"{w_path}: missing array 'coef_{first}' ({cfg_path} field 'n_layers' is "
                f"{n_layers}; the file holds {n_coefs} coef_ arrays)"
            )
        n_in = _config_int(cfg, "n_inputs", cfg_path, lo=1, hi=POLICY_MAX_BYTES // 8)
        hidden = cfg["hidden_layer_sizes"]
        if (
            not isinstance(hidden, list)
            or len(hidden) != n_layers - 1
            or not all(_is_int(h) and h >= 1 for h in hidden)
        ):
            raise ValueError(
                f"{cfg_path}: field 'hidden_layer_sizes' must list {n_layers - 1} positive "
                f"integers (n_layers is {n_layers}); got {_short(hidden)}"
            )
        cfg_classes = cfg["classes"]
        if (
            not isinstance(cfg_classes, list)
            or len(cfg_classes) < 2
            or not all(_is_int(c) for c in cfg_classes)
            or len(set(cfg_classes)) != len(cfg_classes)
        ):
            raise ValueError(
                f"{cfg_path}: field 'classes' must list at least two distinct integers; "
                f"got {_short(cfg_classes)}"
            )
        names = ["mean", "scale", "classes"]
        names += [f"{k}_{i}" for i in range(n_layers) for k in ("coef", "intercept")]
        for name in names:
            if name not in arrays:
                raise ValueError(f"{w_path}: missing array {name!r}")
            if arrays[name].dtype.kind not in "biuf":
                raise ValueError(
                    f"{w_path}: array {name!r} must be numeric; got dtype {arrays[name].dtype}"
                )
        classes = arrays["classes"]
        if classes.ndim != 1 or classes.dtype.kind not in "iu" or classes.tolist() != cfg_classes:
            raise ValueError(f"{w_path}: array 'classes' does not match {cfg_path} field 'classes'")
        n_out = 1 if classes.shape[0] == 2 else classes.shape[0]
        widths = [n_in, *(int(h) for h in hidden), n_out]
        expect: dict[str, tuple[int, ...]] = {"mean": (n_in,), "scale": (n_in,)}
        for i in range(n_layers):
            expect[f"coef_{i}"] = (widths[i], widths[i + 1])
            expect[f"intercept_{i}"] = (widths[i + 1],)
        for name, shape in expect.items():
            if arrays[name].shape != shape:
                raise ValueError(
                    f"{w_path}: array {name!r} has shape {arrays[name].shape}; expected {shape}"
                )
            if not np.all(np.isfinite(arrays[name])):
                raise ValueError(f"{w_path}: array {name!r} has NaN or infinite values")
        if np.any(arrays["scale"] == 0):
            i = int(np.flatnonzero(arrays["scale"] == 0)[0])
            raise ValueError(f"{w_path}: array 'scale' is 0 at index {i}; scales must be nonzero")
        obj = cls(
            tuple(int(h) for h in hidden),
            activation=str(cfg["activation"]),
            test_fraction=_config_float(cfg, "test_fraction", cfg_path, 0.2),
            max_iter=_config_int(cfg, "max_iter", cfg_path, lo=0, hi=2**62, default=500),
            alpha=_config_float(cfg, "alpha", cfg_path, 1e-4),
            seed=_config_int(cfg, "seed", cfg_path, lo=-(2**63), hi=2**63 - 1, default=0),
        )
        obj.mean_ = arrays["mean"].astype(np.float64)
        obj.scale_ = arrays["scale"].astype(np.float64)
        obj.classes_ = classes.astype(np.int64)
        obj.coefs_ = [arrays[f"coef_{i}"].astype(np.float64) for i in range(n_layers)]
        obj.intercepts_ = [arrays[f"intercept_{i}"].astype(np.float64) for i in range(n_layers)]
        obj.n_samples_ = _config_int(cfg, "n_samples", cfg_path, lo=0, hi=2**62, default=0)
        # A missing accuracy (JSON null: NaN was written) is NaN; 0.0 stays 0.0.
        obj.train_accuracy_ = _config_float(cfg, "train_accuracy", cfg_path, float("nan"))
        obj.test_accuracy_ = _config_float(cfg, "test_accuracy", cfg_path, float("nan"))
        meta = cfg.get("metadata") or {}
        if not isinstance(meta, dict):
            raise ValueError(f"{cfg_path}: field 'metadata' must be a JSON object")
        obj.metadata_ = dict(meta)
        return obj


#: Bound on the size of a cloned policy's ``weights.npz`` arrays (uncompressed) and config.
POLICY_MAX_BYTES = 256 << 20
CONFIG_MAX_BYTES = 1 << 20


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _read_config(cfg_path: Path) -> dict[str, Any]:
    if cfg_path.stat().st_size > CONFIG_MAX_BYTES:
        raise ValueError(f"{cfg_path}: over {CONFIG_MAX_BYTES} bytes; not a cloned policy's config")
    try:
        cfg = json.loads(cfg_path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(f"{cfg_path}: not UTF-8 text ({exc})") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{cfg_path}: not valid JSON ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
        raise ValueError(f"{cfg_path}: field 'format' must be {FORMAT!r}")
    for key in ("activation", "hidden_layer_sizes", "n_layers", "n_inputs", "classes"):
        if key not in cfg:
            raise ValueError(f"{cfg_path}: missing field {key!r}")
    if not isinstance(cfg["activation"], str) or cfg["activation"] not in _ACTIVATIONS:
        raise ValueError(f"{cfg_path}: field 'activation' must be one of {_ACTIVATIONS}")
    return cfg


def _config_int(
    cfg: dict[str, Any], key: str, cfg_path: Path, *, lo: int, hi: int, default: int | None = None
) -> int:
    value: Any = cfg.get(key, default)
    if not _is_int(value) or not lo <= value <= hi:
        raise ValueError(
            f"{cfg_path}: field {key!r} must be an integer in [{lo}, {hi}]; got {_short(value)}"
        )
    return int(value)


def _config_float(cfg: dict[str, Any], key: str, cfg_path: Path, default: float) -> float:
    value = cfg.get(key)
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{cfg_path}: field {key!r} must be a number; got {_short(value)}")
    return float(value)


class _StatePolicy:
    """A cloned policy applied to internal states of ``env``: ``(B, state_dim) -> (B,)``."""

    deterministic = True

    def __init__(self, cloned: ClonedPolicy, env: BatchedEnv) -> None:
        self.cloned = cloned
        self.env = env

    def __call__(self, states: FloatArray) -> IntArray:
        return self.cloned.predict(self.env.state_to_obs(states))
