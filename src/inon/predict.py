"""Inference: load a saved egocentric model folder and answer P(in) and P(on) for one trial.

The scans go through the same RGB-D transformation as training (`inon.features.rgbd`), and the
object data through the embeddings that were saved with the model, so a model folder works on
any machine with the same inon version and the paper's data fetched (the object table names the
objects). Scans (`Scan`) are read by `inon.ingest.scans`, the one decoder of every path.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Unpack

import numpy as np
import torch

from inon.choices import RELATIONS
from inon.data import load_manifest, load_objects
from inon.errors import InonError
from inon.features.errors import FeatureError
from inon.features.language import LanguageEncoder
from inon.features.objects import ObjectEmbeddings, embed_registered, encoders_from_names
from inon.features.relief import (
    SEVERAL_CANDIDATES,
    LookedAt,
    located_relief_of_pooled,
    whole_image,
)
from inon.features.rgbd import pooled_scans, rgbd_features_of_pooled
from inon.features.vision import VisionEncoder
from inon.ingest.scans import Scan
from inon.modelfolder import FolderContents, ModelFolder, load_model_folder, save_model_folder
from inon.models.ego import EgoModel
from inon.models.inputs import ModelInputs, model_inputs, scan_inputs
from inon.models.rowwise import rowwise_softmax, rowwise_twin
from inon.objects import ObjectInfo, ObjectRegistry, ObjectTable
from inon.records import Abstention
from inon.trials import Trial, TrialsError
from inon.trials.location import TargetLocation, in_image


class PredictError(InonError):
    """Inputs that cannot be predicted on (unreadable scans, unknown objects, a bad model)."""


@dataclass(frozen=True)
class Prediction:
    grasped: str
    target: str
    p_in: float | None  # None when the model folder has no IN model
    p_on: float | None
    target_is_container: bool  # IN models were trained on container targets only
    calibrated: bool = False  # probabilities temperature-scaled on dev at training time
    scan_used: bool = True  # False: answered from object data alone (the prior, no scan)
    model: str | None = None  # which model answered (`inon.modelfolder.ModelFolder.name`)
    # Where the detector looked, in the colour image's pixels (None: no scan).
    looked_at: LookedAt | None = None
    target_location: TargetLocation | None = None  # the location it was given, if any
    # Why it answers no P(in) / P(on) for these scans (None: it answers).
    abstained: str | None = None

    def decision(self, relation: str, min_confidence: float) -> str | None:
        """yes / no when the model is at least this confident either way, else abstain."""
        p = self.p_in if relation == "in" else self.p_on
        if self.abstained is not None:
            return "abstain"
        if p is None:
            return None
        if max(p, 1 - p) < min_confidence:
            return "abstain"
        return "yes" if p >= 0.5 else "no"

    def to_json(self) -> dict[str, object]:
        return {
            "grasped": self.grasped,
            "target": self.target,
            "p_in": self.p_in,
            "p_on": self.p_on,
            "calibrated": self.calibrated,
            "target_is_container": self.target_is_container,
            "scan_used": self.scan_used,
            "model": self.model,
            "looked_at": None if self.looked_at is None else self.looked_at.to_json(),
            "target_location": None
            if self.target_location is None
            else self.target_location.to_json(),
            "abstained": self.abstained,
        }


def _check_finite(probabilities: list[float], relation: str) -> None:
    """Never a NaN as an answer: a non-finite probability means damaged weights or inputs."""
    if not all(math.isfinite(p) for p in probabilities):
        bad = next(p for p in probabilities if not math.isfinite(p))
        raise PredictError(
            f"the model gave a non-finite P({relation}) ({bad}), not a probability: its "
            "weights or inputs are damaged"
        )


def _yes_probabilities(
    models: Mapping[str, torch.nn.Module],
    inputs: ModelInputs,
    temperature: Callable[[str], float],
) -> dict[str, list[float]]:
    """Per relation, each example's calibrated P(yes) from its model (never a non-finite);
    the softmax is taken row by row, so a batch's rows are their answers alone."""
    probabilities: dict[str, list[float]] = {}
    with torch.inference_mode():
        for relation, model in models.items():
            logits = model(**inputs) / temperature(relation)
            yes = rowwise_softmax(logits)[:, 1].tolist()  # Python floats, exactly the values
            _check_finite(yes, relation)
            probabilities[relation] = yes
    return probabilities


def _predictions(
    grasped: Sequence[ObjectInfo],
    target: Sequence[ObjectInfo],
    probabilities: dict[str, list[float]],
    *,
    calibrated: bool,
    scan_used: bool = True,
    model: str | None = None,
    looked_at: Sequence[LookedAt] | None = None,
    locations: Sequence[TargetLocation | None] | None = None,
) -> list[Prediction]:
    """One `Prediction` per (grasped, target) pair, from `_yes_probabilities`; a scan whose
    detector found several candidate targets and was given no location abstains."""
    out = []
    for i, (g, t) in enumerate(zip(grasped, target, strict=True)):
        looked = None if looked_at is None else looked_at[i]
        abstained = SEVERAL_CANDIDATES if looked is not None and looked.several else None
        out.append(
            Prediction(
                grasped=g.name,
                target=t.name,
                p_in=probabilities["in"][i] if "in" in probabilities and not abstained else None,
                p_on=probabilities["on"][i] if "on" in probabilities and not abstained else None,
                target_is_container=t.is_container,
                calibrated=calibrated,
                scan_used=scan_used,
                looked_at=looked,
                target_location=None if locations is None else locations[i],
                abstained=abstained,
                model=model,
            )
        )
    return out


def _image_size(scan: Scan) -> tuple[int, int]:
    """A scan's (width, height) in pixels."""
    height, width = np.shape(scan.rgb)[:2]
    return int(width), int(height)


class Predictor:
    """A loaded model folder ready to answer P(in), P(on) for trials of named objects.

    Names resolve against the paper's objects and, given a registry, the registered ones.
    A registered object (or a paper object with registered extra photos) is embedded with
    the model's own encoders the first time it is asked about (cached in the registry);
    the paper's objects use the embeddings saved with the model.
    """

    def __init__(
        self,
        folder: ModelFolder,
        objects: ObjectTable,
        embeddings: ObjectEmbeddings | None = None,
        *,
        registry: ObjectRegistry | None = None,
        vision_weights: Path | None = None,
        glove_file: Path | None = None,
    ) -> None:
        saved, prior = folder.ego, folder.prior
        embeddings = embeddings if embeddings is not None else folder.embeddings
        if (saved.config.object_data or prior is not None) and embeddings is None:
            raise PredictError("an object-data model needs object embeddings")
        self.folder = folder
        self.saved = saved
        self.prior = prior
        # What a batch of several trials runs: the row-wise twins of the models, so that each
        # trial's answer is bit for bit its answer alone on any CPU (`inon.models.rowwise`).
        self._twins = {r: rowwise_twin(m) for r, m in saved.models.items()}
        self._prior_twins = (
            {} if prior is None else {r: rowwise_twin(m) for r, m in prior.models.items()}
        )
        # Temperature scaling fitted on dev by the trainer (absent: raw probabilities).
        self.temperature: dict[str, float] = dict(folder.training.temperature)
        self.objects = objects if registry is None else registry.object_table(objects)
        self._paper_objects = objects
        self.embeddings = embeddings if saved.config.object_data or prior is not None else None
        self.registry = registry
        self._from_registry = set() if registry is None else set(registry.names)
        self._embedded: set[str] = set()
        self._encoder_files = (vision_weights, glove_file)
        self._encoders: tuple[VisionEncoder, LanguageEncoder] | None = None
        self._lock = threading.Lock()
        if prior is not None and embeddings is not None:
            given = embeddings.encoders
            for modality, name in prior.encoders.items():
                if given.get(modality) != name:
                    raise PredictError(
                        f"the model's object-data prior was trained with {modality} encoder "
                        f"{name!r} but the embeddings given come from {given.get(modality)!r}"
                    )

    @classmethod
    def load(
        cls,
        directory: str | Path | None = None,
        *,
        root: str | Path | None = None,
        embeddings: ObjectEmbeddings | None = None,
        registry: ObjectRegistry | None = None,
        vision_weights: Path | None = None,
        glove_file: Path | None = None,
    ) -> Predictor:
        """Load a model folder (`inon.modelfolder`; None: the detector shipped with inon).

        root: the paper's data (default: the installed copy), for the object table.
        embeddings: object embeddings to use instead of those saved with the model; they must
        come from the encoders the model was trained with.
        registry: the user's objects (`inon.objects.ObjectRegistry`), answered for too.
        vision_weights, glove_file: the files of a model's ResNet-152 / GloVe-file encoder,
        needed only to embed registered objects for such a model.
        """
        try:
            manifest_sha256: str | None = load_manifest().digest
        except InonError:
            manifest_sha256 = None  # no installed manifest to compare against
        folder = load_model_folder(
            directory,
            expect_encoders=None if embeddings is None else embeddings.encoders,
            expect_manifest_sha256=manifest_sha256,
        )
        return cls(
            folder,
            load_objects(root),
            embeddings,
            registry=registry,
            vision_weights=vision_weights,
            glove_file=glove_file,
        )

    @property
    def model_name(self) -> str:
        """How answers name this model (its folder's id; `shipped-` for the shipped one)."""
        return self.folder.name

    def refresh_objects(self) -> None:
        """Re-read the registry: objects registered (or removed, or given new photos) since
        the predictor was loaded are answered for as they are now."""
        if self.registry is None:
            return
        with self._lock:
            self.objects = self.registry.object_table(self._paper_objects)
            self._from_registry = set(self.registry.names)
            self._embedded.clear()  # recomputed on next use (from the registry's cache)

    def object_embeddings(self, names: Sequence[str]) -> ObjectEmbeddings:
        """Embeddings holding every one of `names` (resolved names): registered objects are
        embedded with the model's encoders on first use."""
        if self.embeddings is None:
            raise PredictError("this model reads no object data")
        with self._lock:
            todo = [
                n
                for n in dict.fromkeys(names)
                if n in self._from_registry and n not in self._embedded
            ]
            if todo and self.registry is not None:
                if self._encoders is None:
                    try:
                        self._encoders = encoders_from_names(
                            self.embeddings.encoders,
                            vision_weights=self._encoder_files[0],
                            glove_file=self._encoder_files[1],
                        )
                    except FeatureError as error:
                        raise PredictError(
                            f"cannot answer for registered object(s) {', '.join(todo)}: "
                            f"{error.reason}"
                        ) from error
                fresh = embed_registered(
                    [self.objects.resolve(n) for n in todo], self.registry, *self._encoders
                )
                self.embeddings = self.embeddings.updated(fresh)
                self._embedded.update(todo)
            return self.embeddings

    def _inputs(
        self,
        pre: Sequence[Scan],
        post: Sequence[Scan],
        grasped: Sequence[str],
        target: Sequence[str],
        locations: Sequence[TargetLocation | None],
    ) -> tuple[ModelInputs, list[LookedAt]]:
        """The models' inputs and where each trial's detector looks (M_att: the window at
        the target; the paper's M_ego: the whole image)."""
        # Each trial is pooled once; M_att reads only its relief, M_ego the paper's input.
        pooled = [
            pooled_scans(before.rgb, after.rgb, before.depth, after.depth)
            for before, after in zip(pre, post, strict=True)
        ]
        color: np.ndarray | None = None
        depth: np.ndarray | None = None
        relief: np.ndarray | None = None
        object_deltas: tuple[np.ndarray, np.ndarray] | None = None
        if self.saved.config.detector == "attention":
            try:
                found = [
                    located_relief_of_pooled(scans, _image_size(scan), location)
                    for scans, scan, location in zip(pooled, pre, locations, strict=True)
                ]
            except TrialsError as error:  # a target location outside the image
                raise PredictError(error.reason) from None
            relief = np.stack([features for features, _ in found])
            looked = [where for _, where in found]
        else:
            color, depth = rgbd_features_of_pooled(pooled)
            looked = []
            for scan, location in zip(pre, locations, strict=True):
                height, width = scan.rgb.shape[:2]
                if location is not None:  # checked as M_att checks it, though not used
                    try:
                        in_image(location, width, height)
                    except TrialsError as error:
                        raise PredictError(error.reason) from None
                looked.append(whole_image(width, height))
        if self.saved.config.object_data and self.embeddings is not None:
            embeddings = self.object_embeddings([*grasped, *target])
            object_deltas = embeddings.pair_deltas(grasped, target)
        inputs = scan_inputs(color, depth, relief, object_deltas)
        return inputs, looked

    def predict_many(
        self,
        pre: Sequence[Scan],
        post: Sequence[Scan],
        grasped: Sequence[str],
        target: Sequence[str],
        *,
        target_locations: Sequence[TargetLocation | None] | None = None,
    ) -> list[Prediction]:
        """P(in), P(on) for N trials in one batch, each bit for bit its answer alone (a batch
        runs the models' row-wise twins, `inon.models.rowwise`). target_locations: per trial,
        where O_T is in its scans (`TargetLocation`, None: found in the pre scan; see
        `predict`)."""
        locations = [None] * len(pre) if target_locations is None else list(target_locations)
        if not len(pre) == len(post) == len(grasped) == len(target) == len(locations):
            raise PredictError(
                "pre, post, grasped, target and target_locations must have one entry per trial"
            )
        grasped_info = [self.objects.resolve(name) for name in grasped]
        target_info = [self.objects.resolve(name) for name in target]
        inputs, looked = self._inputs(
            pre, post, [o.name for o in grasped_info], [o.name for o in target_info], locations
        )
        chosen = self._twins if len(pre) > 1 else self.saved.models
        in_order: dict[str, torch.nn.Module] = {
            r: chosen[r] for r in RELATIONS if r in self.saved.models
        }
        probabilities = _yes_probabilities(
            in_order, inputs, lambda relation: self.temperature.get(relation, 1.0)
        )
        return _predictions(
            grasped_info,
            target_info,
            probabilities,
            calibrated=all(r in self.temperature for r in in_order),
            model=self.model_name,
            looked_at=looked,
            locations=locations,
        )

    def predict_prior_many(self, grasped: Sequence[str], target: Sequence[str]) -> list[Prediction]:
        """P(in), P(on) for N pairs from object data alone (no scan): the object-data prior
        saved with the model, for planning before a drop ("will A go in B?")."""
        if len(grasped) != len(target):
            raise PredictError("grasped and target must have one entry per pair")
        if self.prior is None or self.embeddings is None:
            raise PredictError(
                "this model folder has no object-data prior, so it cannot answer without "
                "scans; train it again with `inon experiment train-model` (it saves one)"
            )
        grasped_info = [self.objects.resolve(name) for name in grasped]
        target_info = [self.objects.resolve(name) for name in target]
        names_g, names_t = [o.name for o in grasped_info], [o.name for o in target_info]
        embeddings = self.object_embeddings([*names_g, *names_t])
        vision_delta, language_delta = embeddings.pair_deltas(names_g, names_t)
        inputs = model_inputs(vision_delta=vision_delta, language_delta=language_delta)
        models = self._prior_twins if len(grasped) > 1 else self.prior.models
        probabilities = _yes_probabilities(models, inputs, self.prior.temperature)
        return _predictions(
            grasped_info,
            target_info,
            probabilities,
            calibrated=self.prior.calibrated,
            scan_used=False,
            model=self.model_name,
        )

    def predict_prior(self, *, grasped: str, target: str) -> Prediction:
        """P(in), P(on) for one pair from object data alone (no scan)."""
        return self.predict_prior_many([grasped], [target])[0]

    def abstention_stats(
        self, min_confidence: float, *, prior: bool = False
    ) -> dict[str, Abstention | None]:
        """Per relation, the test-fold coverage and accuracy measured at training time at the
        highest threshold not above `min_confidence` (None when the folder has none)."""
        record = self.folder.prior_training if prior else self.folder.training
        out: dict[str, Abstention | None] = {}
        for relation, figures in (record.relations if record is not None else {}).items():
            calibration = figures.calibration
            out[relation] = (
                None if calibration is None else calibration.abstention_at(min_confidence)
            )
        return out

    def answer(
        self, prediction: Prediction, min_confidence: float | None = None
    ) -> dict[str, object]:
        """The JSON answer of `inon predict` (and of `inon serve`): the prediction (saying so
        when it came from object data alone), and with `min_confidence` the decision per
        relation (yes / no / abstain) and the test-fold coverage and accuracy measured at that
        setting (the prior's own, for an answer without scans)."""
        prior = not prediction.scan_used
        answer = prediction.to_json()
        if prior:
            answer["answered_by"] = "object-data prior (no scan)"
        if min_confidence is not None:
            relations = self.prior.models if prior and self.prior else self.saved.models
            answer["min_confidence"] = min_confidence
            answer["decision"] = {r: prediction.decision(r, min_confidence) for r in relations}
            expected = self.abstention_stats(min_confidence, prior=prior)
            answer["expected_at_this_setting"] = {
                r: None if at is None else asdict(at) for r, at in expected.items()
            }
        return answer

    def predict(
        self,
        pre: Scan,
        post: Scan,
        *,
        grasped: str,
        target: str,
        target_location: TargetLocation | None = None,
    ) -> Prediction:
        """P(in), P(on) for one trial.

        target_location: where O_T is in the scans (`inon.trials.TargetLocation`: a pixel, a
        box or a 3D point with the intrinsics; see `inon.trials.location`), the place the
        robot aimed at.
        M_att then attends to the target there; without it, it finds O_T in the pre scan,
        and when it finds several candidates the prediction abstains (`abstained` says why;
        `looked_at.candidates` lists them). The answer's `looked_at` is the box it read, in
        the colour image's pixels (the whole image for the paper's M_ego, which reads all
        of it and takes no location)."""
        return self.predict_many(
            [pre], [post], [grasped], [target], target_locations=[target_location]
        )[0]

    def predict_trial(
        self, trial: Trial, target_location: TargetLocation | None = None
    ) -> Prediction:
        return self.predict(
            Scan(trial.pre_rgb, trial.pre_depth),
            Scan(trial.post_rgb, trial.post_depth),
            grasped=trial.grasped,
            target=trial.target,
            target_location=target_location,
        )


def save_predictor(
    directory: str | Path, models: Mapping[str, EgoModel], **contents: Unpack[FolderContents]
) -> Path:
    """Save trained models ({"in": ..., "on": ...}) as a model folder `Predictor.load` reads
    (`inon.modelfolder.save_model_folder`: replaced whole, never half).

    Object-data models keep the object embeddings they were trained with beside the weights,
    so prediction needs neither the encoders nor their weights on the machine it runs on.
    `prior`: object-data models ({"in": ..., "on": ...}, `ObjectDataClassifier`) that answer
    with no scan (`Predictor.predict_prior`), saved with their embeddings too. `summary`: the
    training summary; `provenance`: how the models were trained (for the model card).
    """
    try:
        manifest_sha256: str | None = load_manifest().digest
    except InonError:
        manifest_sha256 = None
    return save_model_folder(directory, models, manifest_sha256=manifest_sha256, **contents)
