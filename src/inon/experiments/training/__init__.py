"""Training the detector people use: `train-model` (the calibrated egocentric models and the
object-data prior beside them), from scratch or fine-tuned from a model folder."""
