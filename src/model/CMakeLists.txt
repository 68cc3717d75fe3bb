# Torch-free: config, value formats, the model file, the inference runtime, the generator.
danceformer_add_stage(model DEPS base audio motion curves)
