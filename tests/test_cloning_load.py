"""The cloned-policy loader against tampered and damaged folders: bounded, one error type."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzing import FUZZ
from irlkit.cloning import ClonedPolicy


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], bytes]:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 2))
    y = (X[:, 0] > 0).astype(int) + (X[:, 1] > 0.5).astype(int)
    out = ClonedPolicy((5, 4), max_iter=20).fit(X, y).save(tmp_path_factory.mktemp("p") / "pol")
    cfg = json.loads((out / "config.json").read_text())
    return out, cfg, (out / "weights.npz").read_bytes()


def _folder(tmp_path: Path, cfg: dict[str, Any] | bytes, weights: bytes) -> Path:
    folder = tmp_path / "tampered"
    folder.mkdir(exist_ok=True)
    raw = cfg if isinstance(cfg, bytes) else json.dumps(cfg).encode()
    (folder / "config.json").write_bytes(raw)
    (folder / "weights.npz").write_bytes(weights)
    return folder


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"n_layers": 1_000_000_000}, r"missing array 'coef_3'.*'n_layers' is 1000000000"),
        ({"n_layers": 0}, r"field 'n_layers' must be an integer in \[1, "),
        ({"n_layers": -1}, r"field 'n_layers' must be an integer in \[1, "),
        ({"n_layers": "3"}, r"field 'n_layers' must be an integer"),
        ({"n_layers": 2}, r"'hidden_layer_sizes' must list 1 positive integers"),
        ({"hidden_layer_sizes": [5, -4]}, r"'hidden_layer_sizes' must list 2 positive"),
        ({"n_inputs": 10**30}, r"field 'n_inputs' must be an integer"),
        ({"classes": [0]}, r"field 'classes' must list at least two distinct integers"),
        ({"classes": [0, 0, 1]}, r"field 'classes' must list at least two distinct"),
        ({"activation": ["relu"]}, r"field 'activation' must be one of"),
        ({"test_accuracy": "high"}, r"field 'test_accuracy' must be a number"),
        ({"metadata": [1]}, r"field 'metadata' must be a JSON object"),
    ],
)
def test_a_tampered_config_is_refused_by_name(
    tmp_path: Path, saved: tuple[Path, dict[str, Any], bytes], change: dict[str, Any], message: str
) -> None:
    _, cfg, weights = saved
    folder = _folder(tmp_path, {**cfg, **change}, weights)
    with pytest.raises(ValueError, match=message):
        ClonedPolicy.load(folder)


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def test_a_zero_scale_is_refused(tmp_path: Path, saved: tuple[Path, dict[str, Any], bytes]) -> None:
    out, cfg, _ = saved
    arrays = dict(np.load(out / "weights.npz"))
    arrays["scale"] = np.array([1.0, 0.0])
    folder = _folder(tmp_path, cfg, _npz(arrays))
    with pytest.raises(ValueError, match=r"weights\.npz: array 'scale' is 0 at index 1"):
        ClonedPolicy.load(folder)


def test_non_utf8_config_and_random_weights_name_the_file(
    tmp_path: Path, saved: tuple[Path, dict[str, Any], bytes]
) -> None:
    _, cfg, weights = saved
    folder = _folder(tmp_path, b"\xff\xfe{" + json.dumps(cfg).encode("utf-16"), weights)
    with pytest.raises(ValueError, match=r"config\.json: not UTF-8 text"):
        ClonedPolicy.load(folder)
    folder = _folder(tmp_path, cfg, np.random.default_rng(1).bytes(2000))
    with pytest.raises(ValueError, match=r"weights\.npz: not a readable npz file") as info:
        ClonedPolicy.load(folder)
    assert "pickle" not in str(info.value)


_CFG_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True),
    st.text(max_size=5),
    st.lists(st.integers(-3, 8), max_size=5),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
_ARRAY_NAMES = ["mean", "scale", "classes", "coef_0", "intercept_0", "coef_1", "intercept_1"]
_ARRAY_NAMES += ["coef_2", "intercept_2", "coef_3", "extra"]


@st.composite
def _weights(draw: st.DrawFn, good: bytes) -> bytes:
    kind = draw(st.sampled_from(["good", "mutate", "truncate", "arrays"]))
    if kind == "good":
        return good
    if kind == "truncate":
        return good[: draw(st.integers(0, len(good)))]
    if kind == "mutate":
        body = bytearray(good)
        for _ in range(draw(st.integers(1, 6))):
            body[draw(st.integers(0, len(body) - 1))] = draw(st.integers(0, 255))
        return bytes(body)
    arrays: dict[str, np.ndarray] = {}
    for name in draw(st.lists(st.sampled_from(_ARRAY_NAMES), max_size=11, unique=True)):
        shape = tuple(draw(st.lists(st.integers(0, 6), max_size=3)))
        dtype = draw(st.sampled_from(["f8", "f4", "i8", "?", "U2", "c8"]))
        arrays[name] = np.full(shape, draw(st.sampled_from([0, 1, -1, 2])), dtype=dtype)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in arrays.items():
            member = io.BytesIO()
            np.save(member, v)
            zf.writestr(f"{k}.npy", member.getvalue())
    return buf.getvalue()


def test_the_policy_loader_raises_only_value_errors(
    tmp_path: Path, saved: tuple[Path, dict[str, Any], bytes]
) -> None:
    _, cfg, good = saved

    @FUZZ
    @given(
        changes=st.dictionaries(st.sampled_from(sorted(cfg)), _CFG_VALUES, max_size=4),
        drop=st.lists(st.sampled_from(sorted(cfg)), max_size=2),
        weights=_weights(good),
    )
    def check(changes: dict[str, Any], drop: list[str], weights: bytes) -> None:
        tampered = {k: v for k, v in {**cfg, **changes}.items() if k not in drop}
        folder = _folder(tmp_path, json.dumps(tampered).encode(), weights)
        try:
            policy = ClonedPolicy.load(folder)
        except ValueError:
            return
        actions = policy.predict(np.zeros((3, policy.mean_.shape[0])))
        assert set(actions.tolist()) <= set(policy.classes_.tolist())

    check()
