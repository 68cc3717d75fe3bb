danceformer_add_stage(model DEPS base audio motion curves TORCH)
