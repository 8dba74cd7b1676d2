"""A bank of per-class HMMs and its file format (pure numpy; no features, items or phases).

A bank holds one HMM per class -- the per-item models of Sharif et al.
(eq. 22) or λ_T and λ_P of Stefanov et al. -- with the class names, free-form
training provenance, and what its domain layer stores beside the models: extra
JSON metadata keys (:attr:`HmmBank.metadata`) and extra named numeric arrays
(:attr:`HmmBank.arrays`). What the classes are, how raw input becomes
observations and how a stream is scored online belong to the domain layers:

- :mod:`intentsim.systems.prosthesis.item_hmm_bank`: Gaussian models, one per
  item, over the feature sets of Sharif et al. (metadata ``feature_set``,
  ``moving_average_window``; arrays ``scaler_mean``, ``scaler_scale``,
  ``item_positions``);
- :mod:`intentsim.systems.teleop.phase_hmm_bank`: two categorical models,
  transport and positioning, scored over the windows of Stefanov et al.
  (metadata ``emission_pseudocount``).

File format (``.npz`` read with ``allow_pickle=False``): a 0-d string array
``metadata`` holding JSON -- ``format``, ``format_version``, ``kind``,
``classes``, ``n_states``, ``n_features``, ``covariance_layout``, ``training``
and the domain layer's keys -- and numeric arrays ``k{i}_startprob``,
``k{i}_transmat`` and ``k{i}_means`` + ``k{i}_covars`` (Gaussian) or
``k{i}_emissionprob`` (categorical) per class, plus the domain layer's arrays.
``kind`` (``"gaussian"`` or ``"categorical"``) is the models' emission type,
which says which per-class arrays the file holds; a loader may ask for the kind
it expects. Files written before this module was split (format version 1, with
every domain's keys in every file, e.g. ``emission_pseudocount`` in a Gaussian
bank) read unchanged: keys a domain layer does not use are kept in
:attr:`HmmBank.metadata` and ignored. :func:`load_bank` rejects anything else
with a ValueError that names the file.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from intentsim.systems.shared.hmm_forward import (
    CategoricalEmissions,
    GaussianEmissions,
    HmmParameters,
)
from intentsim.systems.shared.npz_files import read_npz
from intentsim.systems.shared.output_files import write_npz

BANK_FORMAT = "intentsim-hmm-bank"
BANK_FORMAT_VERSION = 1
#: Emission types of a bank's models, as the file's ``kind`` key names them.
KINDS = ("gaussian", "categorical")
#: Metadata keys this module writes; a bank's own :attr:`HmmBank.metadata` cannot use them.
RESERVED_KEYS = ("format", "format_version", "kind", "classes", "n_states", "n_features",
                 "covariance_layout", "training")
#: Names of the per-class model arrays (and the metadata) in a file.
_MODEL_ARRAY = re.compile(r"metadata|k\d+_(startprob|transmat|means|covars|emissionprob)")


def _kind_of(emissions) -> str:
    return "gaussian" if isinstance(emissions, GaussianEmissions) else "categorical"


@dataclasses.dataclass(frozen=True, eq=False)
class HmmBank:
    """Per-class HMMs, their class names and what the file keeps beside them.

    Attributes:
        classes: class names, one per model (at least 2, unique).
        models: the trained parameters, one :class:`HmmParameters` per class, all
            Gaussian (one covariance layout) or all categorical, with one
            number of features (or symbols).
        training: free-form JSON-serialisable provenance.
        metadata: the domain layer's JSON-serialisable metadata keys (none of
            :data:`RESERVED_KEYS`).
        arrays: the domain layer's named numeric arrays (stored as float).
    """

    classes: tuple[str, ...]
    models: tuple[HmmParameters, ...]
    training: dict = dataclasses.field(default_factory=dict)
    metadata: dict = dataclasses.field(default_factory=dict)
    arrays: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        classes = tuple(str(c) for c in self.classes)
        models = tuple(self.models)
        if len(classes) < 2:
            raise ValueError(f"a bank needs at least 2 classes, got {len(classes)}")
        if len(set(classes)) != len(classes):
            raise ValueError(f"class names must be unique, got {list(classes)}")
        if len(models) != len(classes):
            raise ValueError(f"{len(classes)} classes but {len(models)} models")
        for c, m in zip(classes, models, strict=True):
            if not isinstance(m, HmmParameters):
                raise ValueError(f"model of class {c!r} is not an HmmParameters")
        if len({type(m.emissions) for m in models}) != 1:
            raise ValueError("a bank's models must be all Gaussian or all categorical")
        dims = {m.emissions.n_features for m in models}
        if len(dims) != 1:
            raise ValueError(f"all models must have the same number of features, got {dims}")
        if isinstance(models[0].emissions, GaussianEmissions):
            layouts = {m.emissions.layout for m in models}
            if len(layouts) != 1:
                raise ValueError(f"all models must have the same covariance layout, got {layouts}")
        metadata = dict(self.metadata)
        reserved = sorted(set(metadata) & set(RESERVED_KEYS))
        if reserved:
            raise ValueError(f"metadata keys {reserved} are the file format's own")
        for name, value in (("metadata", metadata), ("training", self.training)):
            try:
                json.dumps(value)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name} must be JSON-serialisable ({e})") from None
        arrays = {}
        for name, value in dict(self.arrays).items():
            if not isinstance(name, str) or _MODEL_ARRAY.fullmatch(name):
                raise ValueError(f"array name {name!r} is taken by the file format")
            value = np.asarray(value)
            if value.dtype.kind not in "fiu":
                raise ValueError(f"array {name!r} must be numeric, got dtype {value.dtype}")
            arrays[name] = np.array(value, dtype=float)
        object.__setattr__(self, "classes", classes)
        object.__setattr__(self, "models", models)
        object.__setattr__(self, "training", dict(self.training))
        object.__setattr__(self, "metadata", metadata)
        object.__setattr__(self, "arrays", arrays)

    @property
    def kind(self) -> str:
        """``"gaussian"`` or ``"categorical"``: the models' emission type."""
        return _kind_of(self.models[0].emissions)

    @property
    def n_classes(self) -> int:
        return len(self.classes)

    @property
    def n_features(self) -> int:
        """Feature dimension D (Gaussian) or number of symbols M (categorical)."""
        return self.models[0].emissions.n_features

    @property
    def n_states(self) -> tuple[int, ...]:
        return tuple(m.n_states for m in self.models)

    @property
    def covariance_layout(self) -> str | None:
        """The Gaussian models' covariance layout (``"diag"``/``"full"``), else None."""
        e = self.models[0].emissions
        return e.layout if isinstance(e, GaussianEmissions) else None

    def save(self, path) -> Path:
        """:func:`save_bank` of this bank."""
        return save_bank(self, path)

    def to_hmmlearn(self, k: int):
        """Class k's trained model as an hmmlearn ``GaussianHMM`` / ``CategoricalHMM``."""
        from hmmlearn import hmm

        m = self.models[k]
        e = m.emissions
        if isinstance(e, GaussianEmissions):
            out = hmm.GaussianHMM(m.n_states, covariance_type=e.layout)
            out.n_features = e.n_features
            out.means_ = e.means.copy()
            out.covars_ = e.covars.copy()
        else:
            out = hmm.CategoricalHMM(m.n_states, n_features=self.n_features)
            out.emissionprob_ = e.emissionprob.copy()
        out.startprob_ = m.startprob.copy()
        out.transmat_ = m.transmat.copy()
        return out

    @classmethod
    def from_hmmlearn(cls, models, classes, **fields) -> HmmBank:
        """A bank from fitted hmmlearn models (stored as trained); ``fields`` as the attributes."""
        return cls(tuple(classes), tuple(HmmParameters.from_hmmlearn(m) for m in models),
                   **fields)


# ---------------------------------------------------------------- files


def _metadata(bank: HmmBank) -> dict:
    return {
        "format": BANK_FORMAT,
        "format_version": BANK_FORMAT_VERSION,
        "kind": bank.kind,
        "classes": list(bank.classes),
        "n_states": list(bank.n_states),
        "n_features": bank.n_features,
        "covariance_layout": bank.covariance_layout,
        **bank.metadata,
        "training": bank.training,
    }


def save_bank(bank: HmmBank, path) -> Path:
    """Write ``bank`` to ``path`` (exactly that name; atomically replaced). Returns the path."""
    path = Path(path)
    arrays = {"metadata": np.array(json.dumps(_metadata(bank), sort_keys=True))}
    for k, m in enumerate(bank.models):
        arrays[f"k{k}_startprob"] = m.startprob
        arrays[f"k{k}_transmat"] = m.transmat
        if isinstance(m.emissions, GaussianEmissions):
            arrays[f"k{k}_means"] = m.emissions.means
            arrays[f"k{k}_covars"] = m.emissions.covars
        else:
            arrays[f"k{k}_emissionprob"] = m.emissions.emissionprob
    arrays.update(bank.arrays)
    write_npz(path, arrays)
    return path


class BankView:
    """Read-through properties of a domain bank that wraps an :class:`HmmBank` as ``bank``."""

    bank: HmmBank

    @property
    def classes(self) -> tuple[str, ...]:
        return self.bank.classes

    @property
    def models(self) -> tuple[HmmParameters, ...]:
        """The models as trained."""
        return self.bank.models

    @property
    def n_classes(self) -> int:
        return self.bank.n_classes

    @property
    def n_features(self) -> int:
        """Observation dimension (features D, or symbols M)."""
        return self.bank.n_features

    @property
    def n_states(self) -> tuple[int, ...]:
        return self.bank.n_states

    @property
    def training(self) -> dict:
        return self.bank.training


class _Reader:
    """Arrays read from a bank file, with errors that name the file."""

    def __init__(self, npz, source: str):
        self.npz, self.source = npz, source

    def fail(self, message: str):
        raise ValueError(f"{self.source}: {message}")

    def array(self, name: str, ndim: int | None = None) -> np.ndarray:
        if name not in self.npz:
            self.fail(f"HMM bank file lacks array {name!r} (truncated or not a bank)")
        value = self.npz[name]
        if value.dtype.kind not in "fiu" or (ndim is not None and value.ndim != ndim):
            dims = "" if ndim is None else f" with {ndim} dimensions"
            self.fail(f"array {name!r} must be numeric{dims}")
        return value.astype(float)


def _read_bank(npz: dict, source: str, kind: str | None) -> HmmBank:
    r = _Reader(npz, source)
    if "metadata" not in npz:
        r.fail("not an HMM bank file (no metadata)")
    raw = npz["metadata"]
    if raw.dtype.kind != "U" or raw.shape != ():
        r.fail("metadata must be a JSON string")
    try:
        meta = json.loads(str(raw))
    except json.JSONDecodeError as e:
        r.fail(f"metadata is not valid JSON ({e})")
    if not isinstance(meta, dict) or meta.get("format") != BANK_FORMAT:
        r.fail(f"not an HMM bank file (format is not {BANK_FORMAT!r})")
    version = meta.get("format_version")
    if version != BANK_FORMAT_VERSION:
        r.fail(
            f"HMM bank format version {version!r} is not supported (this intentsim reads "
            f"version {BANK_FORMAT_VERSION}); retrain or convert the model"
        )
    file_kind = meta.get("kind")
    if file_kind not in KINDS:
        r.fail(f"unknown HMM bank kind {file_kind!r}")
    if kind is not None and file_kind != kind:
        r.fail(f"this is a {file_kind} HMM bank, expected a {kind} one")
    classes = meta.get("classes")
    if not isinstance(classes, list) or not all(isinstance(c, str) for c in classes):
        r.fail("metadata 'classes' must be a list of names")
    models = []
    for k in range(len(classes)):
        pi, a = r.array(f"k{k}_startprob", 1), r.array(f"k{k}_transmat", 2)
        if file_kind == "gaussian":
            layout = meta.get("covariance_layout")
            covars = r.array(f"k{k}_covars", 2 if layout == "diag" else 3)
            emissions = GaussianEmissions(r.array(f"k{k}_means", 2), covars, layout)
        else:
            emissions = CategoricalEmissions(r.array(f"k{k}_emissionprob", 2))
        models.append(HmmParameters(pi, a, emissions))
    extra = {name: r.array(name) for name in npz if not _MODEL_ARRAY.fullmatch(name)}
    bank = HmmBank(
        tuple(classes),
        tuple(models),
        training=meta.get("training") or {},
        metadata={key: value for key, value in meta.items() if key not in RESERVED_KEYS},
        arrays=extra,
    )
    if list(bank.n_states) != meta.get("n_states") or bank.n_features != meta.get("n_features"):
        r.fail("metadata n_states / n_features disagree with the stored arrays")
    return bank


def load_bank(path, kind: str | None = None, convert: Callable[[HmmBank], object] | None = None):
    """Read a bank written by :func:`save_bank`.

    Args:
        path: the ``.npz`` file.
        kind: if given, the kind the caller needs (``"gaussian"``/``"categorical"``).
        convert: if given, called on the bank read (a domain layer's constructor,
            e.g. ``ItemHmmBank``); its ValueErrors name the file like the
            loader's own, and its result is returned.

    Returns:
        The :class:`HmmBank`, or ``convert(bank)``.

    Raises:
        ValueError: naming the file, for anything that is not a valid bank of the
            requested kind: a missing or unreadable file, not an .npz, a corrupt or
            truncated archive, pickled content, missing
            or malformed arrays, other format version, wrong kind, or what
            ``convert`` rejects.
    """
    source = str(path)
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS} or None, got {kind!r}")
    arrays = read_npz(path, "HMM bank")
    try:
        bank = _read_bank(arrays, source, kind)
    except ValueError as e:
        if str(e).startswith(source):
            raise
        raise ValueError(f"{source}: invalid HMM bank file: {e}") from None
    if convert is None:
        return bank
    try:
        return convert(bank)
    except ValueError as e:
        raise ValueError(f"{source}: invalid HMM bank file: {e}") from None
