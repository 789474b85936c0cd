"""The table engine: rows as data (`spec`), the row models, the job runner, stages, resumable
parts, cache keys, results writing, the training settings, the experiment context and the
physics prior it holds (`physics_prior`)."""
