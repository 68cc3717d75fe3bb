# Song -> dance: the steps `generate`, `evaluate --data` and the public API (src/api) share
# (Torch-free): beats and key times, features, the two stages, curves, grounding, cleanup, export.
danceformer_add_stage(pipeline DEPS base motion audio curves cleanup io eval model)
